// Profile <-> JSON, and the atomic save (temp file, fsync, rename, directory fsync): the box
// must never lose a saved profile to a crash or a power cut (SPEC section 6).
#include "firmware-app/storage/profile_io.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <type_traits>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <limits>
#include <mutex>
#include <sstream>
#include <unordered_set>
#include <utility>

#include "firmware-app/storage/io_error.hpp"
#include "pipeline/calibration.hpp"
#include "pipeline/error.hpp"
#include "pipeline/eye_solver.hpp"
#include "pipeline/layout.hpp"
#include "pipeline/limits.hpp"
#include "pipeline/text.hpp"

namespace facebox {
namespace {

using Json = nlohmann::ordered_json;

constexpr const char* kFormat = "facebox-profile";
constexpr int kVersion = 1;
constexpr int kMaxFrameSide = 8192;  // the config's camera.width/height limit

std::string formatNumber(double value) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%g", value);
    return buf;
}

std::mutex hook_mutex;
std::function<void(const std::string&)> save_hook;

// The shortest decimal that reads back as the same float, so files say 512.5, not
// 512.5000610351562.
double tidy(float value) {
    char buf[32];
    const auto result = std::to_chars(buf, buf + sizeof buf, value);
    *result.ptr = '\0';
    return std::strtod(buf, nullptr);
}

Json pointsToJson(const std::vector<Vec2>& points, const std::string& what) {
    Json array = Json::array();
    for (std::size_t i = 0; i < points.size(); ++i) {
        if (!std::isfinite(points[i].x) || !std::isfinite(points[i].y)) {
            throw Error("cannot save profile: " + what + " position " + std::to_string(i) +
                        " is not a number (marker never tracked?)");
        }
        array.push_back(Json::array({tidy(points[i].x), tidy(points[i].y)}));
    }
    return array;
}

Json qualityToJson(const QualityReport& quality) {
    Json regions = Json::array();
    for (const RegionQuality& r : quality.regions) {
        // JSON has no infinity: a singular basis has condition null.
        const Json condition = std::isfinite(r.condition) ? Json(r.condition) : Json(nullptr);
        regions.push_back({{"region", r.region},
                           {"markers", r.markers},
                           {"blendshapes", r.blendshapes},
                           {"condition", condition},
                           {"sigma_min", r.sigma_min}});
    }
    Json pairs = Json::array();
    for (const BasisPair& p : quality.pairs) {
        pairs.push_back({{"region", p.region},
                         {"a", p.a},
                         {"b", p.b},
                         {"cosine", p.cosine},
                         {"kind", p.opposing() ? "opposing" : "parallel"}});
    }
    return {{"regions", regions}, {"pairs", pairs}, {"warnings", quality.warnings}};
}

Json eyeSampleToJson(const EyeSample& s) {
    return {{"pupil", {tidy(s.pupil.x), tidy(s.pupil.y)}},
            {"upper_lid", tidy(s.upper_lid)},
            {"lower_lid", tidy(s.lower_lid)},
            {"iris_radius", tidy(s.iris_radius)},
            {"found", tidy(s.found)},
            {"frames", s.frames}};
}

// "eyes": one object per Layout::eyes entry: its side, the rest sample and the captured steps
// by name (a step not captured is left out).
Json eyesToJson(const std::vector<EyeProfile>& eyes) {
    Json out = Json::array();
    for (const EyeProfile& e : eyes) {
        Json steps = Json::object();
        for (int k = 0; k < kEyeStepCount; ++k) {
            const EyeSample& s = e.steps[static_cast<std::size_t>(k)];
            if (s.frames > 0) steps[eyeStepName(static_cast<EyeStep>(k))] = eyeSampleToJson(s);
        }
        out.push_back({{"side", eyeSideName(e.side)},
                       {"rest", eyeSampleToJson(e.rest)},
                       {"steps", steps}});
    }
    return out;
}

std::string nowUtc() {
    const std::time_t now = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
    std::tm tm{};
    gmtime_r(&now, &tm);
    char buf[32];
    std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
    return buf;
}

// Containers holding only scalars go on one line; others one child per line. Keeps a point
// or a region's quality on one line, and the file diffable.
void writePretty(std::ostringstream& out, const Json& value, std::size_t depth) {
    const bool leaf = std::none_of(value.begin(), value.end(),
                                   [](const Json& child) { return child.is_structured(); });
    if (!value.is_structured() || value.empty() || leaf) {
        out << value.dump();
        return;
    }
    const std::string indent(2 * (depth + 1), ' ');
    out << (value.is_object() ? "{\n" : "[\n");
    std::size_t i = 0;
    for (auto it = value.begin(); it != value.end(); ++it, ++i) {
        out << indent;
        if (value.is_object()) out << Json(it.key()).dump() << ": ";
        writePretty(out, *it, depth + 1);
        out << (i + 1 < value.size() ? ",\n" : "\n");
    }
    out << std::string(2 * depth, ' ') << (value.is_object() ? "}" : "]");
}

// mkstemp() in RAII form: the file is closed and unlinked unless it was renamed into place.
class TempFile {
  public:
    explicit TempFile(std::string path_template)
        : path_(std::move(path_template)), fd_(::mkstemp(path_.data())), created_(fd_ >= 0) {}
    ~TempFile() {
        if (fd_ >= 0) ::close(fd_);
        if (created_ && !committed_) ::unlink(path_.c_str());
    }
    TempFile(const TempFile&) = delete;
    TempFile& operator=(const TempFile&) = delete;

    [[nodiscard]] bool created() const { return created_; }
    [[nodiscard]] int fd() const { return fd_; }
    [[nodiscard]] const std::string& path() const { return path_; }
    int close() { return ::close(std::exchange(fd_, -1)); }
    void commit() { committed_ = true; }

  private:
    std::string path_;
    int fd_;
    bool created_;
    bool committed_ = false;
};

// Throws `message(): strerror(errno)` unless `ok`; errno is read before the message is built.
template <typename Message>
void check(bool ok, Message&& message) {
    if (ok) return;
    const int err = errno;
    throw IoError(message(), err);
}

void writeAll(const TempFile& file, const std::string& data, const std::string& path) {
    std::size_t done = 0;
    while (done < data.size()) {
        const ssize_t n = ::write(file.fd(), data.data() + done, data.size() - done);
        if (n < 0 && errno == EINTR) continue;
        check(n >= 0, [&] { return path + ": cannot write " + file.path(); });
        done += static_cast<std::size_t>(n);
    }
}

// Without this the rename may not survive a power cut; say so rather than pretend.
void syncDirectory(const std::string& dir, const std::string& path) {
    const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    check(fd >= 0, [&] { return path + ": saved, but cannot open " + dir + " to sync it"; });
    const int rc = ::fsync(fd);
    const int err = errno;
    ::close(fd);
    errno = err;
    check(rc == 0, [&] { return path + ": saved, but syncing " + dir + " failed"; });
}

// Json::parse with the path of the value being read, so that a number JSON can write but a
// double cannot hold (1e400, a 400-digit integer) fails as "P.json: rest[0][1]: number out of
// range", not as nlohmann's unlocated out_of_range exception.
class PathTrackingSax : public nlohmann::detail::json_sax_dom_parser<Json> {
  public:
    using Base = nlohmann::detail::json_sax_dom_parser<Json>;
    PathTrackingSax(Json& root, const std::string& name) : Base(root, true), name_(name) {}

    bool null() { return done(Base::null()); }
    bool boolean(bool v) { return done(Base::boolean(v)); }
    bool number_integer(number_integer_t v) { return done(Base::number_integer(v)); }
    bool number_unsigned(number_unsigned_t v) { return done(Base::number_unsigned(v)); }
    bool number_float(number_float_t v, const string_t& s) { return done(Base::number_float(v, s)); }
    bool string(string_t& v) { return done(Base::string(v)); }
    bool binary(binary_t& v) { return done(Base::binary(v)); }
    bool start_object(std::size_t n) {
        stack_.push_back({false, 0, {}});
        return Base::start_object(n);
    }
    bool key(string_t& k) {
        stack_.back().key = k;
        return Base::key(k);
    }
    bool end_object() {
        stack_.pop_back();
        return done(Base::end_object());
    }
    bool start_array(std::size_t n) {
        stack_.push_back({true, 0, {}});
        return Base::start_array(n);
    }
    bool end_array() {
        stack_.pop_back();
        return done(Base::end_array());
    }
    template <class Exception>
    bool parse_error(std::size_t position, const std::string& token, const Exception& ex) {
        if constexpr (std::is_base_of_v<nlohmann::detail::out_of_range, Exception>) {
            throw Error(name_ + ": " + (stack_.empty() ? std::string("value") : path()) +
                        ": number out of range (" + quote(token.substr(0, 40)) + ")");
        }
        return Base::parse_error(position, token, ex);
    }

  private:
    struct Level {
        bool array;
        std::size_t index;
        std::string key;
    };
    bool done(bool ok) {
        if (!stack_.empty() && stack_.back().array) ++stack_.back().index;
        return ok;
    }
    [[nodiscard]] std::string path() const {
        std::string out;
        for (const Level& l : stack_) {
            if (l.array) {
                out += "[" + std::to_string(l.index) + "]";
            } else {
                out += (out.empty() ? "" : ".") + l.key;
            }
        }
        return out;
    }
    const std::string& name_;
    std::vector<Level> stack_;
};

// Field access with messages that name the file and the field ("P.json: quality.pairs[1].a:
// expected a string, got number").
class ProfileParser {
  public:
    explicit ProfileParser(const std::string& name) : name_(name) {}

    [[noreturn]] void fail(const std::string& message) const {
        throw Error(name_ + ": " + message);
    }

    const Json& need(const Json& object, const std::string& key, const std::string& where) const {
        const auto it = object.find(key);
        if (it == object.end()) fail("missing field \"" + where + key + "\"");
        return *it;
    }
    void expect(const Json& value, bool ok, const std::string& field, const char* what) const {
        if (!ok) fail(field + ": expected " + what + ", got " + value.type_name());
    }
    std::string string(const Json& object, const std::string& key, const std::string& where) const {
        const Json& v = need(object, key, where);
        expect(v, v.is_string(), where + key, "a string");
        return v.get<std::string>();
    }
    double number(const Json& object, const std::string& key, const std::string& where) const {
        const Json& v = need(object, key, where);
        expect(v, v.is_number(), where + key, "a number");
        return v.get<double>();
    }
    double number(const Json& object, const std::string& key, const std::string& where,
                  double low, double high) const {
        const double v = number(object, key, where);
        if (!std::isfinite(v) || v < low || v > high) {
            fail(where + key + ": must be between " + formatNumber(low) + " and " +
                 formatNumber(high) + ", got " + formatNumber(v));
        }
        return v;
    }
    int integer(const Json& object, const std::string& key, const std::string& where, int low,
                int high) const {
        const Json& v = need(object, key, where);
        expect(v, v.is_number_integer(), where + key, "an integer");
        // Compared as 64-bit: get<int>() would wrap 4294967297 to 1.
        const bool in_range = v.is_number_unsigned()
                                  ? v.get<std::uint64_t>() <= static_cast<std::uint64_t>(high)
                                  : v.get<std::int64_t>() >= low && v.get<std::int64_t>() <= high;
        if (!in_range) {
            fail(where + key + ": must be between " + std::to_string(low) + " and " +
                 std::to_string(high) + ", got " + v.dump());
        }
        return static_cast<int>(v.get<std::int64_t>());
    }
    const Json& array(const Json& object, const std::string& key, const std::string& where) const {
        const Json& v = need(object, key, where);
        expect(v, v.is_array(), where + key, "an array");
        return v;
    }
    // A list of at most `limit` distinct names, each a usable name (no control characters,
    // at most LayoutLimits::kNameBytes), checked in linear time.
    std::vector<std::string> names(const Json& object, const std::string& key,
                                   std::size_t limit) const {
        std::vector<std::string> out;
        const Json& list = array(object, key, "");
        if (list.size() > limit) {
            fail(key + ": " + std::to_string(list.size()) + " names, at most " +
                 std::to_string(limit) + " allowed");
        }
        std::unordered_set<std::string> seen;
        for (std::size_t i = 0; i < list.size(); ++i) {
            const std::string at = key + "[" + std::to_string(i) + "]";
            expect(list[i], list[i].is_string(), at, "a string");
            out.push_back(list[i].get<std::string>());
            checkName(out.back(), at);
            if (!seen.insert(out.back()).second) {
                fail(key + ": " + quote(out.back()) + " is listed twice");
            }
        }
        return out;
    }
    void checkName(const std::string& name, const std::string& field) const {
        if (name.empty()) fail(field + ": must not be empty");
        if (name.size() > LayoutLimits::kNameBytes) {
            fail(field + ": " + quote(name, 20) + " is longer than " +
                 std::to_string(LayoutLimits::kNameBytes) + " bytes");
        }
        if (hasControlCharacter(name)) {
            fail(field + ": " + quote(name) + " contains a control character");
        }
    }
    std::vector<Vec2> points(const Json& list, const std::string& field, std::size_t count) const {
        expect(list, list.is_array(), field, "an array of [x, y]");
        if (list.size() != count) {
            fail(field + " has " + std::to_string(list.size()) + " positions, expected " +
                 std::to_string(count) + " (one per marker)");
        }
        std::vector<Vec2> out;
        for (std::size_t i = 0; i < list.size(); ++i) {
            const Json& p = list[i];
            const std::string at = field + "[" + std::to_string(i) + "]";
            const bool ok = p.is_array() && p.size() == 2 && p[0].is_number() && p[1].is_number();
            expect(p, ok, at, "[x, y] numbers");
            const double x = p[0].get<double>();
            const double y = p[1].get<double>();
            // Pixels of a frame no camera exceeds; the configured frame is checkProfileMatches'.
            if (!std::isfinite(x) || !std::isfinite(y) || x < 0 || y < 0 || x >= kMaxFrameSide ||
                y >= kMaxFrameSide) {
                fail(at + ": [" + formatNumber(x) + ", " + formatNumber(y) +
                     "] is not a position in a camera frame (0 to " +
                     std::to_string(kMaxFrameSide) + " pixels)");
            }
            out.push_back({static_cast<float>(x), static_cast<float>(y)});
        }
        return out;
    }

  private:
    const std::string& name_;
};

QualityReport parseQuality(const ProfileParser& in, const Json& root) {
    const Json& q = in.need(root, "quality", "");
    in.expect(q, q.is_object(), "quality", "an object");
    QualityReport report;
    const Json& regions = in.array(q, "regions", "quality.");
    for (std::size_t i = 0; i < regions.size(); ++i) {
        const std::string where = "quality.regions[" + std::to_string(i) + "].";
        in.expect(regions[i], regions[i].is_object(), where, "an object");
        RegionQuality r;
        r.region = in.string(regions[i], "region", where);
        r.markers = in.integer(regions[i], "markers", where, 0, LayoutLimits::kMarkers);
        r.blendshapes = in.integer(regions[i], "blendshapes", where, 0, LayoutLimits::kMarkers);
        const Json& condition = in.need(regions[i], "condition", where);
        r.condition = condition.is_null() ? std::numeric_limits<double>::infinity()
                                          : in.number(regions[i], "condition", where, 0, 1e300);
        r.sigma_min = in.number(regions[i], "sigma_min", where, 0, 1e300);
        report.regions.push_back(r);
    }
    const Json& pairs = in.array(q, "pairs", "quality.");
    for (std::size_t i = 0; i < pairs.size(); ++i) {
        const std::string where = "quality.pairs[" + std::to_string(i) + "].";
        in.expect(pairs[i], pairs[i].is_object(), where, "an object");
        report.pairs.push_back({in.string(pairs[i], "region", where),
                                in.string(pairs[i], "a", where), in.string(pairs[i], "b", where),
                                in.number(pairs[i], "cosine", where, -1.0001, 1.0001)});
    }
    const Json& warnings = in.array(q, "warnings", "quality.");
    for (std::size_t i = 0; i < warnings.size(); ++i) {
        in.expect(warnings[i], warnings[i].is_string(),
                  "quality.warnings[" + std::to_string(i) + "]", "a string");
        report.warnings.push_back(warnings[i].get<std::string>());
    }
    return report;
}

// "a", "b", "c" (at most 8 names, then "and N more").
EyeSample parseEyeSample(const ProfileParser& in, const Json& v, const std::string& where) {
    in.expect(v, v.is_object(), where, "an object");
    EyeSample s;
    const Json& pupil = in.need(v, "pupil", where + ".");
    const bool ok = pupil.is_array() && pupil.size() == 2 && pupil[0].is_number() &&
                    pupil[1].is_number();
    in.expect(pupil, ok, where + ".pupil", "[x, y] numbers");
    const auto coordinate = [&](double x, const char* axis) {
        if (!std::isfinite(x) || x < -kMaxFrameSide || x > kMaxFrameSide) {
            in.fail(where + ".pupil " + axis + ": " + formatNumber(x) +
                    " is not a position in a camera frame");
        }
        return static_cast<float>(x);
    };
    s.pupil = {coordinate(pupil[0].get<double>(), "x"), coordinate(pupil[1].get<double>(), "y")};
    const std::string w = where + ".";
    s.upper_lid = static_cast<float>(in.number(v, "upper_lid", w, -kMaxFrameSide, kMaxFrameSide));
    s.lower_lid = static_cast<float>(in.number(v, "lower_lid", w, -kMaxFrameSide, kMaxFrameSide));
    s.iris_radius = static_cast<float>(in.number(v, "iris_radius", w, 0.0, kMaxFrameSide));
    s.found = static_cast<float>(in.number(v, "found", w, 0.0, 1.0));
    s.frames = in.integer(v, "frames", w, 0, 1 << 30);
    return s;
}

std::vector<EyeProfile> parseEyes(const ProfileParser& in, const Json& root) {
    std::vector<EyeProfile> out;
    const auto it = root.find("eyes");
    if (it == root.end()) return out;  // a profile made before the eyes, or without them
    in.expect(*it, it->is_array() && it->size() <= 2, "eyes", "an array of at most 2 eyes");
    for (std::size_t i = 0; i < it->size(); ++i) {
        const Json& e = (*it)[i];
        const std::string where = "eyes[" + std::to_string(i) + "]";
        in.expect(e, e.is_object(), where, "an object");
        EyeProfile p;
        const std::string side = in.string(e, "side", where + ".");
        if (side != "left" && side != "right") {
            in.fail(where + ".side: " + quote(side) + " is not \"left\" or \"right\"");
        }
        p.side = side == "left" ? EyeSide::Left : EyeSide::Right;
        p.rest = parseEyeSample(in, in.need(e, "rest", where + "."), where + ".rest");
        const Json& steps = in.need(e, "steps", where + ".");
        in.expect(steps, steps.is_object(), where + ".steps", "an object");
        for (auto s = steps.begin(); s != steps.end(); ++s) {
            const int k = eyeStepIndex(s.key());
            if (k < 0) in.fail(where + ".steps: " + quote(s.key()) + " is not an eye step");
            p.steps[static_cast<std::size_t>(k)] =
                parseEyeSample(in, s.value(), where + ".steps." + s.key());
        }
        out.push_back(p);
    }
    return out;
}

std::string nameList(const std::vector<std::string>& names) {
    std::string out;
    for (std::size_t i = 0; i < names.size() && i < 8; ++i) {
        out += (i > 0 ? ", " : "") + quote(names[i]);
    }
    if (names.size() > 8) out += " and " + std::to_string(names.size() - 8) + " more";
    return out;
}

// Names in `a` that are not in `b`, in `a`'s order.
std::vector<std::string> without(const std::vector<std::string>& a,
                                 const std::vector<std::string>& b) {
    const std::unordered_set<std::string> in_b(b.begin(), b.end());
    std::vector<std::string> out;
    for (const auto& name : a) {
        if (in_b.count(name) == 0) out.push_back(name);
    }
    return out;
}

void describeDifference(std::vector<std::string>& parts, const char* kind,
                        const std::vector<std::string>& in_profile,
                        const std::vector<std::string>& in_config) {
    const auto missing = without(in_config, in_profile);
    const auto extra = without(in_profile, in_config);
    if (!missing.empty()) {
        parts.push_back(std::string(kind) + " missing from the profile: " + nameList(missing));
    }
    if (!extra.empty()) {
        parts.push_back(std::string(kind) + " not in the config: " + nameList(extra));
    }
    if (missing.empty() && extra.empty() && in_profile != in_config) {
        parts.push_back(std::string(kind) + " in a different order");
    }
}

}  // namespace

void writeFileAtomically(const std::string& path, const std::string& data) {
    const std::filesystem::path target(path);
    const std::string dir = target.has_parent_path() ? target.parent_path().string() : ".";
    TempFile temp(
        (std::filesystem::path(dir) / ("." + target.filename().string() + ".tmp-XXXXXX")).string());
    check(temp.created(), [&] { return path + ": cannot create a temporary file in " + dir; });
    writeAll(temp, data, path);
    check(::fsync(temp.fd()) == 0, [&] { return path + ": fsync of " + temp.path() + " failed"; });
    ::fchmod(temp.fd(), 0644);  // mkstemp makes 0600; profiles are not secrets
    check(temp.close() == 0, [&] { return path + ": closing " + temp.path() + " failed"; });
    {
        const std::lock_guard lock(hook_mutex);
        if (save_hook) save_hook(temp.path());
    }
    check(::rename(temp.path().c_str(), path.c_str()) == 0,
          [&] { return path + ": cannot rename " + temp.path() + " over it"; });
    temp.commit();
    syncDirectory(dir, path);
}


int removeStaleTempFiles(const std::string& dir) {
    int removed = 0;
    std::error_code ec;
    for (const auto& entry : std::filesystem::directory_iterator(dir, ec)) {
        const std::string name = entry.path().filename().string();
        const auto tmp = name.rfind(".tmp-");
        // ".NAME.tmp-XXXXXX": the six characters mkstemp fills in.
        if (name.size() < 2 || name[0] != '.' || tmp == std::string::npos || tmp == 0 ||
            name.size() - tmp != 11 || !entry.is_regular_file(ec)) {
            continue;
        }
        if (std::filesystem::remove(entry.path(), ec)) ++removed;
    }
    return removed;
}

Profile profileFromJson(const std::string& text, const std::string& name) {
    const ProfileParser in(name);
    Json root;
    try {
        PathTrackingSax sax(root, name);
        Json::sax_parse(text, &sax);
    } catch (const Json::exception& e) {
        std::string what = e.what();  // "[json.exception.parse_error.101] parse error at ..."
        const auto bracket = what.find("] ");
        in.fail("not valid JSON: " +
                (bracket == std::string::npos ? what : what.substr(bracket + 2)));
    }
    const auto format = root.is_object() ? root.find("format") : root.end();
    if (!root.is_object() || format == root.end() || *format != kFormat) {
        in.fail("not a facebox profile (no \"format\": \"facebox-profile\")");
    }
    const Json& version = in.need(root, "version", "");
    if (!version.is_number_integer() || version.get<int>() != kVersion) {
        in.fail("profile version " + version.dump() +
                " is not supported (this facebox reads version " + std::to_string(kVersion) + ")");
    }
    Profile p;
    p.name = in.string(root, "name", "");
    if (hasControlCharacter(p.name)) in.fail("name: " + quote(p.name) + " contains a control character");
    p.created_utc = in.string(root, "created_utc", "");
    p.layout_fingerprint = in.string(root, "layout_fingerprint", "");
    if (root.contains("lens")) {
        p.lens = in.string(root, "lens", "");
        if (p.lens.size() > 400 || hasControlCharacter(p.lens)) {
            in.fail("lens: not a lens description (over 400 bytes, or control characters)");
        }
    }
    p.markers = in.names(root, "markers", LayoutLimits::kMarkers);
    p.groups = in.names(root, "groups", LayoutLimits::kGroups);
    p.rest = in.points(in.need(root, "rest", ""), "rest", p.markers.size());
    const Json& poses = in.need(root, "poses", "");
    in.expect(poses, poses.is_object(), "poses", "an object");
    for (const auto& group : p.groups) {
        const auto it = poses.find(group);
        if (it == poses.end()) in.fail("poses: no pose for group " + quote(group));
        p.poses.push_back(in.points(*it, "poses." + group, p.markers.size()));
    }
    // Every group has its pose and names are unique, so more poses means one not in "groups".
    if (poses.size() > p.groups.size()) {
        const std::unordered_set<std::string> groups(p.groups.begin(), p.groups.end());
        for (auto it = poses.begin(); it != poses.end(); ++it) {
            if (groups.count(it.key()) == 0) {
                in.fail("poses: " + quote(it.key()) + " is not in \"groups\"");
            }
        }
    }
    p.eyes = parseEyes(in, root);
    p.quality = parseQuality(in, root);
    return p;
}

namespace {

void checkInsideFrame(const std::vector<Vec2>& points, const std::vector<std::string>& markers,
                      const std::string& field, int width, int height, const std::string& path) {
    for (std::size_t i = 0; i < points.size() && i < markers.size(); ++i) {
        const Vec2 p = points[i];
        if (!(p.x >= 0 && p.y >= 0 && p.x < static_cast<float>(width) &&
              p.y < static_cast<float>(height))) {
            throw Error(path + ": " + field + "[" + std::to_string(i) + "] (marker " +
                        quote(markers[i]) + ") at [" + formatNumber(p.x) + ", " +
                        formatNumber(p.y) + "] is outside the " + std::to_string(width) + "x" +
                        std::to_string(height) + " camera frame");
        }
    }
}

}  // namespace

void checkProfileLens(const Profile& profile, const std::string& lens, const std::string& path) {
    if (profile.lens.empty() || lens.empty() || profile.lens == lens) return;
    const auto name = [](const std::string& l) { return l == "none" ? l : quote(l); };
    throw Error(path + ": calibrated through another lens correction than the config's " +
                "([camera.lens] " + name(profile.lens) + ", the config has " + name(lens) +
                "); recalibrate, or use the [camera.lens] the profile was made with");
}

void checkProfileMatches(const Profile& profile, const Layout& layout, const std::string& path,
                         int frame_width, int frame_height) {
    std::vector<std::string> markers, groups;
    for (const MarkerDef& m : layout.markers) markers.push_back(m.name);
    for (const GroupDef& g : layout.groups) groups.push_back(g.name);
    if (profile.layout_fingerprint == layoutFingerprint(layout) && profile.markers == markers &&
        profile.groups == groups) {
        if (frame_width > 0 && frame_height > 0) {
            checkInsideFrame(profile.rest, profile.markers, "rest", frame_width, frame_height,
                             path);
            for (std::size_t g = 0; g < profile.poses.size() && g < profile.groups.size(); ++g) {
                checkInsideFrame(profile.poses[g], profile.markers, "poses." + profile.groups[g],
                                 frame_width, frame_height, path);
            }
        }
        return;
    }
    std::vector<std::string> parts;
    describeDifference(parts, "markers", profile.markers, markers);
    describeDifference(parts, "groups", profile.groups, groups);
    if (parts.empty()) {
        parts.emplace_back(
            "same markers and groups, but regions, blendshapes or influences differ");
    }
    std::string message = path + ": made for a different layout than the config (";
    for (std::size_t i = 0; i < parts.size(); ++i) message += (i > 0 ? "; " : "") + parts[i];
    throw Error(message + "); recalibrate, or use the config the profile was made for");
}

std::string profileToJson(const Profile& profile) {
    if (profile.rest.size() != profile.markers.size() ||
        profile.poses.size() != profile.groups.size()) {
        throw Error("cannot save profile: rest/poses do not match its marker/group lists");
    }
    Json poses = Json::object();
    for (std::size_t g = 0; g < profile.groups.size(); ++g) {
        if (profile.poses[g].size() != profile.markers.size()) {
            throw Error("cannot save profile: pose " + profile.groups[g] + " has " +
                        std::to_string(profile.poses[g].size()) + " positions, expected " +
                        std::to_string(profile.markers.size()));
        }
        poses[profile.groups[g]] = pointsToJson(profile.poses[g], "pose " + profile.groups[g]);
    }
    Json root = {{"format", kFormat},
                 {"version", kVersion},
                 {"name", profile.name},
                 {"created_utc", profile.created_utc.empty() ? nowUtc() : profile.created_utc},
                 {"layout_fingerprint", profile.layout_fingerprint},
                 {"markers", profile.markers},
                 {"groups", profile.groups},
                 {"rest", pointsToJson(profile.rest, "rest")},
                 {"poses", poses}};
    if (!profile.eyes.empty()) root["eyes"] = eyesToJson(profile.eyes);
    if (!profile.lens.empty()) root["lens"] = profile.lens;
    root["quality"] = qualityToJson(profile.quality);
    std::ostringstream out;
    writePretty(out, root, 0);
    out << "\n";
    return out.str();
}

void saveProfile(const Profile& profile, const std::string& path) {
    writeFileAtomically(path, profileToJson(profile));
}

void setProfileSaveHookForTest(std::function<void(const std::string&)> hook) {
    const std::lock_guard lock(hook_mutex);
    save_hook = std::move(hook);
}

Profile loadProfile(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    check(static_cast<bool>(in), [&] { return path + ": cannot read"; });
    std::ostringstream text;
    text << in.rdbuf();
    return profileFromJson(text.str(), path);
}

}  // namespace facebox
