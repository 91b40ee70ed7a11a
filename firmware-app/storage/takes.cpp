// Take recording, listing and crash recovery (see takes.hpp).
#include "firmware-app/storage/takes.hpp"
#include "hal/clock.hpp"

#include <fcntl.h>
#include <sys/statvfs.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <vector>

#include "firmware-app/storage/profile_io.hpp"
#include "firmware-app/storage/io_error.hpp"
#include "pipeline/error.hpp"

namespace facebox {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;
// Start to start. A power cut loses the rows since the last sync that *completed*: up to one
// interval, plus the frame the take thread waits for before it checks, plus the time the next
// sync takes. 0.25 s keeps that within the promised 0.5 s while a sync takes up to ~0.15 s
// (tests/vm's powercut scenario, with 0.5 s end to start: a power cut lost frames up to
// 0.6 s old that the daemon had processed, two syncs then taking some 100-170 ms together).
constexpr auto kSyncInterval = std::chrono::milliseconds(250);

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

// Cuts `p` back to its first `max_lines` complete lines (all complete lines when negative);
// returns how many it kept. Synced, so the cut survives the next power cut too. Streams the
// file in blocks: an hour-long take is hundreds of MB, more than the box should hold in memory.
std::int64_t truncateToLastLine(const fs::path& p, std::int64_t max_lines = -1) {
    std::ifstream in(p, std::ios::binary);
    if (!in) return 0;
    std::vector<char> block(1 << 16);
    std::uint64_t offset = 0;
    std::uint64_t keep = 0;
    std::int64_t lines = 0;
    while (in && (max_lines < 0 || lines < max_lines)) {
        in.read(block.data(), static_cast<std::streamsize>(block.size()));
        const auto n = static_cast<std::size_t>(in.gcount());
        if (n == 0) break;
        for (std::size_t i = 0; i < n && (max_lines < 0 || lines < max_lines); ++i) {
            if (block[i] == '\n') {
                keep = offset + i + 1;
                ++lines;
            }
        }
        offset += n;
    }
    in.close();
    std::error_code ec;
    if (keep != fs::file_size(p, ec) && !ec) fs::resize_file(p, keep, ec);
    const int fd = ::open(p.c_str(), O_WRONLY | O_CLOEXEC);
    if (fd >= 0) {
        ::fsync(fd);
        ::close(fd);
    }
    return lines;
}

// The time_s (second column) of the last complete row of a CSV; 0 when there is none.
double lastRowTime(const fs::path& p) {
    std::ifstream in(p, std::ios::binary | std::ios::ate);
    if (!in) return 0.0;
    const std::streamoff size = in.tellg();
    // A row is at most a few kB: the tail holds the last one whole.
    const std::streamoff from = std::max<std::streamoff>(0, size - 16384);
    in.seekg(from);
    std::string tail(static_cast<std::size_t>(size - from), '\0');
    in.read(tail.data(), static_cast<std::streamsize>(tail.size()));
    if (tail.empty() || tail.back() != '\n') return 0.0;
    tail.pop_back();
    const std::size_t start = tail.rfind('\n');
    const std::string row = start == std::string::npos ? tail : tail.substr(start + 1);
    const std::size_t comma = row.find(',');
    if (comma == std::string::npos) return 0.0;
    char* end = nullptr;
    const double t = std::strtod(row.c_str() + comma + 1, &end);
    return end != row.c_str() + comma + 1 && std::isfinite(t) && t > 0.0 ? t : 0.0;
}

void syncDir(const fs::path& dir) {
    const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (fd < 0) return;
    ::fsync(fd);
    ::close(fd);
}

// Rewrites `p` as `header` + its current text when it holds no complete line (a take cut off
// before its header reached the disk).
void restoreHeader(const fs::path& p, const std::vector<std::string>& columns) {
    std::string header;
    for (std::size_t i = 0; i < columns.size(); ++i) header += (i > 0 ? "," : "") + columns[i];
    header += "\n";
    writeFileAtomically(p.string(), header);
}

// Cuts the CSVs of a take (weights, markers and the Live Link Face CSV `livelink`, when there
// is one) to the frames all hold whole; returns that number of rows.
std::int64_t cutToCommonRows(const fs::path& dir, const std::string& livelink = "") {
    std::vector<fs::path> files{dir / "weights.csv", dir / "markers.csv"};
    std::error_code ec;
    if (!livelink.empty() && fs::exists(dir / livelink, ec)) files.push_back(dir / livelink);
    // The files are written row by row, so a crash can leave one a row ahead: cut the longer
    // ones to the frames all have, and the take is consistent.
    std::vector<std::int64_t> rows;
    for (const fs::path& f : files) rows.push_back(truncateToLastLine(f) - 1);
    const std::int64_t common =
        std::max<std::int64_t>(0, *std::min_element(rows.begin(), rows.end()));
    for (std::size_t i = 0; i < files.size(); ++i) {
        if (rows[i] > common) truncateToLastLine(files[i], common + 1);
    }
    return common;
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
    t.error = j.value("error", "");
    t.slate = j.value("slate", "");
    t.take_number = j.value("take_number", 0);
    t.subject = j.value("subject", "");
    t.livelink_csv = j.value("livelink_csv", "");
    t.video = j.value("video", "");
    t.timecode_start = j.value("timecode_start", "");
    t.video_frames = j.value("video_frames", std::int64_t{0});
    t.video_dropped = j.value("video_dropped", std::int64_t{0});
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
        throw IoError(root + ": cannot create a take directory", ec.value());
    }
    info_.id = dir.filename().string();
    info_.path = dir.string();
    info_.name = meta.name;
    info_.state = "recording";
    info_.started_utc = utcStamp("%Y-%m-%dT%H:%M:%SZ");
    info_.slate = meta.slate;
    info_.take_number = meta.take_number;
    info_.subject = meta.subject;
    // The take directory itself must survive a power cut: its entry in root is synced.
    syncDir(root);
    weights_.emplace((dir / "weights.csv").string(), false);
    weights_->header(weightColumns(layout, true));
    weights_->setTimecodeColumn(true);
    markers_.emplace((dir / "markers.csv").string(), false);
    markers_->header(markerColumns(layout, true));
    markers_->setTimecodeColumn(true);
    if (meta.livelink_csv) {
        info_.livelink_csv = liveLinkCsvName(meta.slate, meta.take_number, meta.subject);
        livelink_.emplace((dir / info_.livelink_csv).string(), layout);
    }
    // Headers on the disk from the start: a take cut off in its first half second is still a
    // readable (empty) take, not a 0-byte file.
    weights_->sync();
    markers_->sync();
    if (livelink_) livelink_->sync();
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
    if (first_ts_ns_ < 0) {
        first_ts_ns_ = frame.timestamp_ns;
        info_.timecode_start = formatTimecode(frame.timecode);
    }
    last_ts_ns_ = frame.timestamp_ns;
    // Time within the take, so every take starts at 0 whatever the camera clock says.
    const double t = static_cast<double>(frame.timestamp_ns - first_ts_ns_) * 1e-9;
    weights_->weightsRow(frame.frame, t, frame);
    markers_->markersRow(frame.frame, t, frame);
    if (livelink_) livelink_->add(frame);
    ++info_.frames;
    info_.duration_s = t;  // so status shows the take growing, not 0 until it is closed
}

bool TakeWriter::syncDue() const {
    return !closed_ && std::chrono::steady_clock::now() - last_sync_ >= kSyncInterval;
}

void TakeWriter::sync() {
    if (closed_) return;
    const auto start = std::chrono::steady_clock::now();
    weights_->sync();
    markers_->sync();
    if (livelink_) livelink_->sync();
    last_sync_ = start;  // the interval runs from the start of a sync, not its end
}

void TakeWriter::close() {
    if (closed_) return;
    closed_ = true;
    weights_->commit();
    markers_->commit();
    if (livelink_) livelink_->commit();
    info_.state = "complete";
    info_.duration_s =
        first_ts_ns_ < 0 ? 0.0 : static_cast<double>(last_ts_ns_ - first_ts_ns_) * 1e-9;
    writeSidecar();
}

void TakeWriter::fail(const std::string& reason) {
    if (closed_) return;
    closed_ = true;
    weights_.reset();  // closes without throwing (and without a final flush: the disk refused)
    markers_.reset();
    livelink_.reset();
    try {
        info_.frames = cutToCommonRows(info_.path, info_.livelink_csv);
        info_.duration_s = lastRowTime(fs::path(info_.path) / "weights.csv");
    } catch (const std::exception&) {
        // Left as they were: recovery cuts them at the next start.
    }
    info_.state = "failed";
    info_.error = reason;
    try {
        writeSidecar();
    } catch (const std::exception&) {
        // Still "recording" on the disk: the next start recovers the take.
    }
}

void TakeWriter::setVideo(const std::string& file, std::int64_t frames, std::int64_t dropped) {
    info_.video = file;
    info_.video_frames = frames;
    info_.video_dropped = dropped;
}

void TakeWriter::writeSidecar() {
    Json j = {{"format", "facebox-take"},      {"version", 1},
                    {"name", info_.name},            {"state", info_.state},
                    {"profile", meta_.profile},      {"config_hash", meta_.config_hash},
                    {"camera", meta_.camera},        {"fps", meta_.fps},
                    {"started_utc", info_.started_utc},
                    {"started_monotonic_ns", mono_start_ns_},
                    {"frames", info_.frames},        {"duration_s", info_.duration_s},
                    {"slate", info_.slate},          {"take_number", info_.take_number},
                    {"subject", info_.subject},      {"timecode_start", info_.timecode_start},
                    {"files", {"weights.csv", "markers.csv"}}};
    if (!info_.livelink_csv.empty()) {
        j["livelink_csv"] = info_.livelink_csv;
        j["files"].push_back(info_.livelink_csv);
    }
    if (!info_.video.empty()) {
        j["video"] = info_.video;
        j["files"].push_back(info_.video);
        j["video_frames"] = info_.video_frames;
        j["video_dropped"] = info_.video_dropped;
    }
    if (!info_.error.empty()) j["error"] = info_.error;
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

std::vector<TakeInfo> recoverTakes(const std::string& root, const Layout* layout,
                                   const std::string& config_hash) {
    std::vector<TakeInfo> recovered;
    std::error_code ec;
    for (const auto& entry : fs::directory_iterator(root, ec)) {
        if (!entry.is_directory()) continue;
        auto j = readSidecar(entry.path());
        if (!j || j->value("state", "") != "recording") continue;
        removeStaleTempFiles(entry.path().string());  // a sidecar rewrite the cut interrupted
        if (layout != nullptr && !config_hash.empty() && j->value("config_hash", "") == config_hash) {
            const std::pair<const char*, std::vector<std::string>> files[] = {
                {"weights.csv", weightColumns(*layout, true)},
                {"markers.csv", markerColumns(*layout, true)}};
            for (const auto& [file, columns] : files) {
                try {
                    if (truncateToLastLine(entry.path() / file) == 0) {
                        restoreHeader(entry.path() / file, columns);
                    }
                } catch (const std::exception&) {
                    // Left without a header; the frames count below still holds.
                }
            }
        }
        try {
            const std::int64_t rows =
                cutToCommonRows(entry.path(), j->value("livelink_csv", std::string()));
            (*j)["state"] = "recovered";
            (*j)["frames"] = rows;
            (*j)["duration_s"] = rows > 0 ? lastRowTime(entry.path() / "weights.csv") : 0.0;
            writeFileAtomically((entry.path() / "take.json").string(), j->dump(1) + "\n");
        } catch (const std::exception&) {
            continue;  // a full or read-only disk: tried again at the next start
        }
        recovered.push_back(infoFrom(entry.path(), *j));
    }
    return recovered;
}

std::int64_t freeBytes(const std::string& dir, bool* read_only) {
    fs::path p(dir);
    std::error_code ec;
    // The take root may not exist yet: ask the file system it will be made on.
    while (!p.empty() && !fs::exists(p, ec) && p.has_parent_path() && p.parent_path() != p) {
        p = p.parent_path();
    }
    struct statvfs st {};
    if (::statvfs(p.empty() ? "." : p.c_str(), &st) != 0) return -1;
    if (read_only != nullptr) *read_only = (st.f_flag & ST_RDONLY) != 0;
    return static_cast<std::int64_t>(st.f_bavail) * static_cast<std::int64_t>(st.f_frsize);
}

}  // namespace facebox
