// Take recording, listing and crash recovery (see takes.hpp).
#include "firmware-app/takes.hpp"
#include "hal/clock.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "firmware-app/profile_io.hpp"
#include "pipeline/error.hpp"

namespace facebox {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;
constexpr auto kSyncInterval = std::chrono::milliseconds(500);

std::string utcStamp(const char* format) {
    const std::time_t t = std::time(nullptr);
    std::tm tm{};
    gmtime_r(&t, &tm);
    char buf[40];
    std::strftime(buf, sizeof buf, format, &tm);
    return buf;
}

std::string sanitise(const std::string& name) {
    std::string out;
    for (char c : name) {
        const bool ok = std::isalnum(static_cast<unsigned char>(c)) != 0 || c == '-' || c == '_';
        out += ok ? c : '_';
    }
    return out.substr(0, 64);
}

// Cuts a file back to its last '\n' and returns the number of complete lines.
// Cuts `p` back to its first `max_lines` complete lines (all complete lines when negative);
// returns how many it kept. Synced, so the cut survives the next power cut too.
std::int64_t truncateToLastLine(const fs::path& p, std::int64_t max_lines = -1) {
    std::ifstream in(p, std::ios::binary);
    if (!in) return 0;
    std::ostringstream s;
    s << in.rdbuf();
    const std::string text = s.str();
    std::size_t keep = 0;
    std::int64_t lines = 0;
    for (std::size_t i = 0; i < text.size() && (max_lines < 0 || lines < max_lines); ++i) {
        if (text[i] == '\n') {
            keep = i + 1;
            ++lines;
        }
    }
    if (keep != text.size()) fs::resize_file(p, keep);
    const int fd = ::open(p.c_str(), O_WRONLY | O_CLOEXEC);
    if (fd >= 0) {
        ::fsync(fd);
        ::close(fd);
    }
    return lines;
}

std::optional<Json> readSidecar(const fs::path& dir) {
    std::ifstream in(dir / "take.json");
    if (!in) return std::nullopt;
    try {
        return Json::parse(in);
    } catch (const Json::exception&) {
        return std::nullopt;
    }
}

TakeInfo infoFrom(const fs::path& dir, const Json& j) {
    TakeInfo t;
    t.id = dir.filename().string();
    t.path = dir.string();
    t.name = j.value("name", "");
    t.state = j.value("state", "");
    t.started_utc = j.value("started_utc", "");
    t.frames = j.value("frames", std::int64_t{0});
    t.duration_s = j.value("duration_s", 0.0);
    return t;
}

}  // namespace

TakeWriter::TakeWriter(const std::string& root, const Layout& layout, const TakeMeta& meta)
    : meta_(meta), mono_start_ns_(monotonicNowNs()), last_sync_(std::chrono::steady_clock::now()) {
    std::error_code ec;
    fs::create_directories(root, ec);
    std::string id = utcStamp("%Y%m%d-%H%M%S");
    if (!meta.name.empty()) id += "-" + sanitise(meta.name);
    fs::path dir = fs::path(root) / id;
    for (int n = 2; fs::exists(dir); ++n) dir = fs::path(root) / (id + "-" + std::to_string(n));
    if (!fs::create_directory(dir, ec)) {
        throw Error(root + ": cannot create a take directory: " + ec.message());
    }
    info_.id = dir.filename().string();
    info_.path = dir.string();
    info_.name = meta.name;
    info_.state = "recording";
    info_.started_utc = utcStamp("%Y-%m-%dT%H:%M:%SZ");
    weights_.emplace((dir / "weights.csv").string(), false);
    weights_->header(weightColumns(layout));
    markers_.emplace((dir / "markers.csv").string(), false);
    markers_->header(markerColumns(layout));
    writeSidecar();
}

TakeWriter::~TakeWriter() {
    try {
        close();
    } catch (const Error&) {
        // Destructors must not throw; the next start recovers the take.
    }
}

void TakeWriter::add(const FrameResult& frame) {
    if (closed_) return;
    if (first_ts_ns_ < 0) first_ts_ns_ = frame.timestamp_ns;
    last_ts_ns_ = frame.timestamp_ns;
    // Time within the take, so every take starts at 0 whatever the camera clock says.
    const double t = static_cast<double>(frame.timestamp_ns - first_ts_ns_) * 1e-9;
    weights_->weightsRow(frame.frame, t, frame.weights);
    markers_->markersRow(frame.frame, t, frame.markers);
    ++info_.frames;
    info_.duration_s = t;  // so status shows the take growing, not 0 until it is closed
}

bool TakeWriter::syncDue() const {
    return !closed_ && std::chrono::steady_clock::now() - last_sync_ >= kSyncInterval;
}

void TakeWriter::sync() {
    if (closed_) return;
    weights_->sync();
    markers_->sync();
    last_sync_ = std::chrono::steady_clock::now();
}

void TakeWriter::close() {
    if (closed_) return;
    closed_ = true;
    weights_->commit();
    markers_->commit();
    info_.state = "complete";
    info_.duration_s =
        first_ts_ns_ < 0 ? 0.0 : static_cast<double>(last_ts_ns_ - first_ts_ns_) * 1e-9;
    writeSidecar();
}

void TakeWriter::writeSidecar() {
    const Json j = {{"format", "facebox-take"},      {"version", 1},
                    {"name", info_.name},            {"state", info_.state},
                    {"profile", meta_.profile},      {"config_hash", meta_.config_hash},
                    {"camera", meta_.camera},        {"fps", meta_.fps},
                    {"started_utc", info_.started_utc},
                    {"started_monotonic_ns", mono_start_ns_},
                    {"frames", info_.frames},        {"duration_s", info_.duration_s},
                    {"files", {"weights.csv", "markers.csv"}}};
    writeFileAtomically((fs::path(info_.path) / "take.json").string(), j.dump(1) + "\n");
}

std::vector<TakeInfo> listTakes(const std::string& root) {
    std::vector<TakeInfo> takes;
    std::error_code ec;
    for (const auto& entry : fs::directory_iterator(root, ec)) {
        if (!entry.is_directory()) continue;
        if (auto j = readSidecar(entry.path())) takes.push_back(infoFrom(entry.path(), *j));
    }
    std::sort(takes.begin(), takes.end(),
              [](const TakeInfo& a, const TakeInfo& b) { return a.id > b.id; });
    return takes;
}

std::vector<TakeInfo> recoverTakes(const std::string& root) {
    std::vector<TakeInfo> recovered;
    std::error_code ec;
    for (const auto& entry : fs::directory_iterator(root, ec)) {
        if (!entry.is_directory()) continue;
        auto j = readSidecar(entry.path());
        if (!j || j->value("state", "") != "recording") continue;
        const std::int64_t weight_rows = truncateToLastLine(entry.path() / "weights.csv") - 1;
        const std::int64_t marker_rows = truncateToLastLine(entry.path() / "markers.csv") - 1;
        // The two files are written row by row, so a crash can leave one a row ahead: cut the
        // longer one to the frames both have, and the take is consistent.
        const std::int64_t rows = std::max<std::int64_t>(0, std::min(weight_rows, marker_rows));
        if (weight_rows > rows) truncateToLastLine(entry.path() / "weights.csv", rows + 1);
        if (marker_rows > rows) truncateToLastLine(entry.path() / "markers.csv", rows + 1);
        (*j)["state"] = "recovered";
        (*j)["frames"] = rows;
        writeFileAtomically((entry.path() / "take.json").string(), j->dump(1) + "\n");
        recovered.push_back(infoFrom(entry.path(), *j));
    }
    return recovered;
}

}  // namespace facebox
