// `facebox synth`: writes a synthetic session with ground truth (SPEC section 2), made by the
// same generator as the demo camera, so the whole offline chain can be checked end to end:
//
//   facebox synth --out s
//   facebox calibrate --config s/facebox.toml --input yuyv:s/frames.yuyv@1280x720
//           $(cat s/calibration.txt) --out s/profile.json
//   facebox replay --config s/facebox.toml --profile s/profile.json
//           --input yuyv:s/frames.yuyv@1280x720 --out s/weights.csv
//   then compare s/weights.csv with s/truth_weights.csv (each command on one line).
//
// Files in DIR: frames.yuyv (raw YUYV frames back to back), facebox.toml (the config used,
// its camera.source pointing at frames.yuyv relative to DIR), calibration.txt (the ranges as
// calibrate arguments, one per line), truth_weights.csv, truth_markers.csv, session.json.
//
// `--rig DIR` renders a real face rig instead (hal/synth/rig_session.hpp; the Face Cap head,
// Face Cap by Bannaflak, https://www.bannaflak.com/face-cap) at 60 fps, and writes the same
// files plus truth_visible.csv (1 where a dot is seen) and README.md (the rig's credit, the
// camera and its lens). The config holds the default layout's markers placed on the rig.
#include <nlohmann/json.hpp>

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <algorithm>
#include <array>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <span>
#include <string>
#include <type_traits>
#include <vector>

#include "firmware-app/commands.hpp"
#include "firmware-app/config.hpp"
#include "firmware-app/default_config.hpp"
#include "firmware-app/progress.hpp"
#include "hal/synth/checkerboard.hpp"
#include "hal/synth/rig_session.hpp"
#include "hal/synth/session.hpp"
#include "pipeline/error.hpp"

namespace facebox {
namespace {

namespace fs = std::filesystem;

struct SynthArgs {
    std::string out;
    std::string frames;
    std::string seed = "1";
    std::string noise = "3";
    std::string config;
    bool quiet = false;
    // --rig
    std::string rig;
    std::string performance = "recorded";
    std::string speed = "1";
    std::string distance = "0.27";
    std::string tilt = "0";
    std::string fov = "70";
    std::string dot_mm = "3.5";
    std::string exposure = "0";
    std::string blur_samples = "5";
    std::string drift = "0";
    std::string white_balance = "0";
    std::string lens;
    std::string slip_px = "0";
    std::string slip_deg = "0";
    std::string seconds = "0";
    std::string rest_frames = "40";
    std::string ramp_frames = "16";
    std::string hold_frames = "24";
    std::string checkerboard;  // "9x6": a checkerboard session instead of a face
};

double parseNumber(const std::string& text, const char* option, double min, double max) {
    char* end = nullptr;
    errno = 0;
    const double v = std::strtod(text.c_str(), &end);
    if (text.empty() || end != text.c_str() + text.size() || errno != 0 || !std::isfinite(v) ||
        v < min || v > max) {
        throw Error(std::string(option) + ": expected a number from " + std::to_string(min) + " to " +
                    std::to_string(max) + ", got '" + text + "'");
    }
    return v;
}

// Numbers are taken as text and parsed here so a bad value is a one-line facebox::Error
// (exit 1) naming the option, like every other bad input.
long long parseWhole(const std::string& text, const char* option, long long min, long long max) {
    long long v = 0;
    const char* end = text.data() + text.size();
    const auto r = std::from_chars(text.data(), end, v);
    if (text.empty() || r.ec != std::errc() || r.ptr != end || v < min || v > max) {
        throw Error(std::string(option) + ": expected a whole number from " + std::to_string(min) +
                    " to " + std::to_string(max) + ", got '" + text + "'");
    }
    return v;
}

std::uint64_t parseSeed(const std::string& text) {
    std::uint64_t v = 0;
    const char* end = text.data() + text.size();
    const auto r = std::from_chars(text.data(), end, v);
    if (text.empty() || r.ec != std::errc() || r.ptr != end) {
        throw Error("--seed: expected a non-negative whole number, got '" + text + "'");
    }
    return v;
}

double parseSigma(const std::string& text) {
    char* end = nullptr;
    errno = 0;
    const double v = std::strtod(text.c_str(), &end);
    if (text.empty() || end != text.c_str() + text.size() || errno != 0 || !std::isfinite(v) ||
        v < 0.0 || v > 64.0) {
        throw Error("--noise: expected a noise sigma from 0 to 64 (8-bit levels), got '" + text + "'");
    }
    return v;
}

std::string readText(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    std::ostringstream s;
    s << in.rdbuf();
    if (!in) throw Error(path + ": cannot read");
    return s.str();
}

// True if a (left-trimmed) TOML line assigns `key`: key, optional blanks, '='.
bool assigns(std::string_view line, std::string_view key) {
    if (line.substr(0, key.size()) != key) return false;
    const auto next = line.find_first_not_of(" \t", key.size());
    return next != std::string_view::npos && line[next] == '=';
}

// The config text with [camera] source replaced (or added), other lines untouched.
std::string withCameraSource(const std::string& text, const std::string& source) {
    const std::string line = "source = \"" + source + "\"  # written by facebox synth; relative "
                             "paths are relative to the directory facebox runs in";
    std::istringstream in(text);
    std::string out;
    std::string l;
    bool in_camera = false;
    bool done = false;
    while (std::getline(in, l)) {
        const auto first = l.find_first_not_of(" \t");
        const std::string_view trimmed =
            first == std::string::npos ? std::string_view() : std::string_view(l).substr(first);
        if (!trimmed.empty() && trimmed.front() == '[') {
            if (in_camera && !done) {  // [camera] had no source line: add one at its end
                out += line + "\n";
                done = true;
            }
            in_camera = trimmed.rfind("[camera]", 0) == 0;
        } else if (in_camera && !done && assigns(trimmed, "source")) {
            out += line + "\n";
            done = true;
            continue;
        }
        out += l + "\n";
    }
    if (!done) out += (in_camera ? "" : "\n[camera]\n") + line + "\n";
    return out;
}

void writeFile(const fs::path& path, const std::string& text) {
    std::ofstream f(path, std::ios::binary | std::ios::trunc);
    f << text;
    f.close();
    if (!f) throw Error(path.string() + ": cannot write: " + std::strerror(errno));
}

std::FILE* openOut(const fs::path& path) {
    std::FILE* f = std::fopen(path.c_str(), "wb");
    if (f == nullptr) throw Error(path.string() + ": cannot write: " + std::strerror(errno));
    return f;
}

struct Outputs {
    fs::path dir;
    std::FILE* frames = nullptr;
    std::FILE* weights = nullptr;
    std::FILE* markers = nullptr;
    std::FILE* visible = nullptr;
    ~Outputs() {
        for (std::FILE* f : {frames, weights, markers, visible}) {
            if (f != nullptr) std::fclose(f);
        }
    }
    void close(std::FILE*& f, const char* name) const {
        const bool bad = std::ferror(f) != 0;
        const bool failed = std::fclose(f) != 0;
        f = nullptr;
        if (bad || failed) throw Error((dir / name).string() + ": write failed: " + std::strerror(errno));
    }
};

void writeHeaders(const Layout& layout, Outputs& o) {
    std::fputs("frame,time_s", o.weights);
    for (const BlendshapeDef& b : layout.blendshapes) std::fprintf(o.weights, ",%s", b.name.c_str());
    std::fputs("\n", o.weights);
    std::fputs("frame,time_s", o.markers);
    for (const MarkerDef& m : layout.markers) {
        std::fprintf(o.markers, ",%s_x,%s_y", m.name.c_str(), m.name.c_str());
    }
    std::fputs("\n", o.markers);
}

// Renders every frame into frames.yuyv and writes both truth tables (SynthSession or
// RigSession; a rig session also writes truth_visible.csv when o.visible is open).
template <class Session>
void writeFrames(Session& session, const Layout& layout, Outputs& o, bool quiet) {
    const auto& opt = session.options();
    std::vector<std::uint8_t> frame(static_cast<std::size_t>(opt.width) * opt.height * 2);
    std::vector<float> weights(layout.blendshapes.size());
    std::vector<Vec2> markers(layout.markers.size());
    writeHeaders(layout, o);
    Progress progress("synth", session.frameCount(), !quiet);
    std::vector<std::uint8_t> visible(layout.markers.size());
    if (o.visible != nullptr) {
        std::fputs("frame,time_s", o.visible);
        for (const MarkerDef& m : layout.markers) std::fprintf(o.visible, ",%s", m.name.c_str());
        std::fputs("\n", o.visible);
    }
    for (int f = 0; f < session.frameCount(); ++f) {
        if constexpr (std::is_same_v<Session, RigSession>) {
            session.render(f, frame, visible);
        } else {
            session.render(f, frame);
        }
        if (std::fwrite(frame.data(), 1, frame.size(), o.frames) != frame.size()) {
            throw Error((o.dir / "frames.yuyv").string() + ": write failed: " + std::strerror(errno));
        }
        session.truth(f, weights, markers);
        const double t = f / opt.fps;
        std::fprintf(o.weights, "%d,%.6f", f, t);
        for (const float w : weights) std::fprintf(o.weights, ",%.6f", static_cast<double>(w));
        std::fputs("\n", o.weights);
        std::fprintf(o.markers, "%d,%.6f", f, t);
        for (const Vec2& p : markers) {
            std::fprintf(o.markers, ",%.4f,%.4f", static_cast<double>(p.x), static_cast<double>(p.y));
        }
        std::fputs("\n", o.markers);
        if (o.visible != nullptr) {
            std::fprintf(o.visible, "%d,%.6f", f, t);
            for (const std::uint8_t v : visible) std::fprintf(o.visible, ",%d", v);
            std::fputs("\n", o.visible);
        }
        progress.update(f + 1);
    }
    progress.finish(session.frameCount());
}

template <class Session>
std::string calibrationArgs(const Session& session, const Layout& layout) {
    const SynthSchedule& s = session.schedule();
    std::string text = "--rest " + std::to_string(s.rest.first) + "-" + std::to_string(s.rest.last) + "\n";
    for (std::size_t g = 0; g < layout.groups.size(); ++g) {
        text += "--pose " + layout.groups[g].name + "=" + std::to_string(s.groups[g].first) + "-" +
                std::to_string(s.groups[g].last) + "\n";
    }
    return text;
}

nlohmann::json sessionJson(const SynthSession& session, const Layout& layout,
                           const std::string& config_from) {
    const SynthOptions& o = session.options();
    const SynthSchedule& s = session.schedule();
    nlohmann::json groups = nlohmann::json::object();
    for (std::size_t g = 0; g < layout.groups.size(); ++g) {
        groups[layout.groups[g].name] = {s.groups[g].first, s.groups[g].last};
    }
    nlohmann::json blendshapes = nlohmann::json::array();
    for (const BlendshapeDef& b : layout.blendshapes) blendshapes.push_back(b.name);
    nlohmann::json markers = nlohmann::json::array();
    for (const MarkerDef& m : layout.markers) markers.push_back(m.name);
    return {
        {"generator", "facebox synth"},
        {"config", config_from},
        {"options",
         {{"width", o.width}, {"height", o.height}, {"fps", o.fps}, {"seed", o.seed},
          {"noise_sigma", o.noise_sigma}, {"shake_px", o.shake_px},
          {"dot_radius_px", o.dot_radius_px}, {"performance_frames", o.performance_frames},
          {"rest_frames", o.rest_frames}, {"ramp_frames", o.ramp_frames},
          {"hold_frames", o.hold_frames}}},
        {"schedule",
         {{"rest", {s.rest.first, s.rest.last}}, {"groups", groups},
          {"performance_start", s.performance_start}, {"total_frames", s.total_frames}}},
        {"frames_file", "frames.yuyv"},
        {"pixel_format", "YUYV"},
        {"blendshapes", blendshapes},
        {"markers", markers},
    };
}

void prepareDir(const fs::path& dir) {
    std::error_code ec;
    fs::create_directories(dir, ec);
    if (ec || !fs::is_directory(dir)) {
        throw Error("--out " + dir.string() + ": cannot create directory: " +
                    (ec ? ec.message() : "a file of that name exists"));
    }
}


// ---- --rig: the real-rig synth ---------------------------------------------------------------

constexpr const char* kRigCredit = "Face Cap by Bannaflak (https://www.bannaflak.com/face-cap)";

std::string fmt(double v) {
    char b[64];
    std::snprintf(b, sizeof b, "%.6g", v);
    return b;
}

// The config text with `key = value` in [camera] replaced (the default config has every key).
std::string withCameraKey(const std::string& text, const std::string& key, const std::string& value) {
    std::istringstream in(text);
    std::string out;
    std::string l;
    bool in_camera = false;
    while (std::getline(in, l)) {
        const auto first = l.find_first_not_of(" \t");
        const std::string_view trimmed =
            first == std::string::npos ? std::string_view() : std::string_view(l).substr(first);
        if (!trimmed.empty() && trimmed.front() == '[') in_camera = trimmed.rfind("[camera]", 0) == 0;
        if (in_camera && assigns(trimmed, key)) {
            out += key + " = " + value + "\n";
            continue;
        }
        out += l + "\n";
    }
    return out;
}

// The layout as TOML: markers at their rig positions, the groups, the blendshapes with the
// influences the rig session computed (omitted where they are 1 over the whole region).
std::string layoutToml(const RigSession& session) {
    const Layout& l = session.layout();
    std::string t =
        "# =============================================================================================\n"
        "# THE DOT LAYOUT, painted on the Face Cap rig by `facebox synth --rig`\n"
        "# Model: " + std::string(kRigCredit) + "\n"
        "# The default layout's dots (names, colours, windows, regions) on the rig's vertices of the\n"
        "# same names; `at` is each dot's projection at rest; influences split a pose between its\n"
        "# blendshapes by the image motion each morph target gives each dot (docs/SYNTH.md).\n"
        "# =============================================================================================\n";
    for (std::size_t m = 0; m < l.markers.size(); ++m) {
        const MarkerDef& d = l.markers[m];
        t += "\n[[marker]]  # rig vertex " + std::to_string(session.dotVertices()[m]) + "\nname = \"" + d.name +
             "\"\ncolor = \"" + (d.color == MarkerColor::Blue ? "blue" : "green") + "\"\nat = [" +
             fmt(d.at.x) + ", " + fmt(d.at.y) + "]\nwindow = [" + std::to_string(d.window_w) + ", " +
             std::to_string(d.window_h) + "]\nregion = \"" + l.regions[d.region] + "\"\n";
    }
    for (const GroupDef& g : l.groups) {
        t += "\n[[group]]\nname = \"" + g.name + "\"\nregion = \"" + l.regions[g.region] + "\"\n";
    }
    for (const BlendshapeDef& b : l.blendshapes) {
        t += "\n[[blendshape]]\nname = \"" + b.name + "\"\ngroup = \"" + l.groups[b.group].name + "\"\n";
        const std::vector<int> region = l.regionMarkers(l.groups[b.group].region);
        const bool all_one = std::all_of(region.begin(), region.end(), [&](int m) { return b.influence[m] == 1.0F; });
        if (all_one) continue;
        t += "[blendshape.influence]\n";
        for (const int m : region) {
            if (b.influence[m] > 0.0F) t += l.markers[m].name + " = " + fmt(b.influence[m]) + "\n";
        }
    }
    return t;
}

// The default config's settings (everything before its dot layout), the camera set to the
// rig synth's size and rate, then the rig layout.
std::string rigConfigText(const std::string& base, const RigSession& session) {
    const std::size_t banner = base.find("# THE DOT LAYOUT");
    std::string head = base;
    if (banner != std::string::npos) {
        const std::size_t line = base.rfind("# ====", banner);
        head = base.substr(0, line == std::string::npos ? banner : line);
    }
    const RigSynthOptions& o = session.options();
    head = withCameraKey(head, "width", std::to_string(o.width));
    head = withCameraKey(head, "height", std::to_string(o.height));
    head = withCameraKey(head, "fps", fmt(o.fps));
    return head + layoutToml(session);
}

std::array<double, 5> parseLens(const std::string& text) {
    std::array<double, 5> k{};
    if (text.empty()) return k;
    std::istringstream in(text);
    std::string cell;
    std::size_t n = 0;
    while (std::getline(in, cell, ',')) {
        if (n >= k.size()) break;
        k[n++] = parseNumber(cell, "--lens", -10.0, 10.0);
    }
    if (n != k.size() || in.rdbuf()->in_avail() != 0) {
        throw Error("--lens: expected k1,k2,p1,p2,k3 (OpenCV order), got '" + text + "'");
    }
    return k;
}

RigSynthOptions rigOptions(const SynthArgs& a) {
    RigSynthOptions o;
    o.rig_dir = a.rig;
    o.seed = parseSeed(a.seed);
    o.noise_sigma = parseSigma(a.noise);
    if (a.performance == "recorded") {
        o.performance = RigPerformanceKind::Recorded;
    } else if (a.performance == "fast") {
        o.performance = RigPerformanceKind::Fast;
    } else if (a.performance == "speech") {
        o.performance = RigPerformanceKind::Speech;
    } else {
        throw Error("--performance: expected recorded, fast or speech, got '" + a.performance + "'");
    }
    o.speed = parseNumber(a.speed, "--speed", 0.1, 10.0);
    o.distance_m = parseNumber(a.distance, "--distance", 0.05, 5.0);
    o.tilt_deg = parseNumber(a.tilt, "--tilt", -60.0, 60.0);
    o.hfov_deg = parseNumber(a.fov, "--fov", 10.0, 150.0);
    o.dot_diameter_mm = parseNumber(a.dot_mm, "--dot-mm", 0.5, 20.0);
    o.exposure = parseNumber(a.exposure, "--exposure", 0.0, 1.0);
    o.blur_samples = static_cast<int>(parseWhole(a.blur_samples, "--blur-samples", 1, 64));
    o.drift = parseNumber(a.drift, "--drift", 0.0, 0.9);
    o.white_balance = parseNumber(a.white_balance, "--white-balance", 0.0, 0.5);
    o.lens = parseLens(a.lens);
    o.slip_px = parseNumber(a.slip_px, "--slip-px", 0.0, 200.0);
    o.slip_deg = parseNumber(a.slip_deg, "--slip-deg", 0.0, 45.0);
    o.performance_seconds = parseNumber(a.seconds, "--seconds", 0.0, 3600.0);
    o.rest_frames = static_cast<int>(parseWhole(a.rest_frames, "--rest-frames", 1, 100000));
    o.ramp_frames = static_cast<int>(parseWhole(a.ramp_frames, "--ramp-frames", 0, 100000));
    o.hold_frames = static_cast<int>(parseWhole(a.hold_frames, "--hold-frames", 1, 100000));
    return o;
}

nlohmann::json rigCamera(const RigSession& s) {
    const RigSynthOptions& o = s.options();
    const auto k = s.intrinsics();
    return {{"model", "pinhole, OpenCV distortion on normalised coordinates, then helmet slip"},
            {"fx", k[0]}, {"fy", k[0]}, {"cx", k[1]}, {"cy", k[2]},
            {"k1", o.lens[0]}, {"k2", o.lens[1]}, {"p1", o.lens[2]}, {"p2", o.lens[3]}, {"k3", o.lens[4]},
            {"distance_m", o.distance_m}, {"tilt_deg", o.tilt_deg}, {"hfov_deg", o.hfov_deg}};
}

nlohmann::json rigSessionJson(const RigSession& s) {
    const RigSynthOptions& o = s.options();
    const SynthSchedule& sc = s.schedule();
    const Layout& layout = s.layout();
    nlohmann::json groups = nlohmann::json::object();
    for (std::size_t g = 0; g < layout.groups.size(); ++g) {
        groups[layout.groups[g].name] = {sc.groups[g].first, sc.groups[g].last};
    }
    nlohmann::json amplitudes = nlohmann::json::object();
    for (std::size_t g = 0; g < layout.groups.size(); ++g) {
        amplitudes[layout.groups[g].name] = s.calibrationAmplitudes()[g];
    }
    nlohmann::json blendshapes = nlohmann::json::array();
    for (const BlendshapeDef& b : layout.blendshapes) blendshapes.push_back(b.name);
    nlohmann::json markers = nlohmann::json::array();
    nlohmann::json vertices = nlohmann::json::object();
    for (std::size_t m = 0; m < layout.markers.size(); ++m) {
        markers.push_back(layout.markers[m].name);
        vertices[layout.markers[m].name] = s.dotVertices()[m];
    }
    const char* perf = o.performance == RigPerformanceKind::Recorded ? "recorded"
                       : o.performance == RigPerformanceKind::Fast   ? "fast"
                                                                     : "speech";
    return {
        {"generator", "facebox synth --rig"},
        {"model", kRigCredit},
        {"rig", o.rig_dir},
        {"options",
         {{"width", o.width}, {"height", o.height}, {"fps", o.fps}, {"seed", o.seed},
          {"noise_sigma", o.noise_sigma}, {"performance", perf}, {"speed", o.speed},
          {"dot_diameter_mm", o.dot_diameter_mm}, {"exposure", o.exposure},
          {"blur_samples", o.blur_samples}, {"drift", o.drift}, {"white_balance", o.white_balance},
          {"slip_px", o.slip_px}, {"slip_deg", o.slip_deg}, {"rest_frames", o.rest_frames},
          {"ramp_frames", o.ramp_frames}, {"hold_frames", o.hold_frames}}},
        {"camera", rigCamera(s)},
        {"schedule",
         {{"rest", {sc.rest.first, sc.rest.last}}, {"groups", groups},
          {"performance_start", sc.performance_start}, {"total_frames", sc.total_frames}}},
        {"calibration_amplitude", amplitudes},
        {"frames_file", "frames.yuyv"},
        {"pixel_format", "YUYV"},
        {"blendshapes", blendshapes},
        {"markers", markers},
        {"dot_vertices", vertices},
    };
}

std::string rigReadme(const RigSession& s) {
    const nlohmann::json cam = rigCamera(s);
    return "# A rig synth session (`facebox synth --rig`)\n\n"
           "Rendered from the Face Cap head: **" + std::string(kRigCredit) + "**. Its author allows use\n"
           "with credit; keep this credit line with these files. It is not covered by facebox's licence.\n\n"
           "Files: frames.yuyv (YUYV " + std::to_string(s.options().width) + "x" + std::to_string(s.options().height) +
           " at " + fmt(s.options().fps) + " fps), facebox.toml, calibration.txt, truth_weights.csv,\n"
           "truth_markers.csv (pixel centres at integer coordinates, x right, y down; lens distortion and\n"
           "slip included), truth_visible.csv (1 = the dot is seen), session.json (options, schedule,\n"
           "camera, the rig vertex of each dot).\n\n"
           "Camera (OpenCV pinhole): fx = fy = " + fmt(cam["fx"]) + ", cx = " + fmt(cam["cx"]) + ", cy = " +
           fmt(cam["cy"]) + "; distortion k1 = " + fmt(cam["k1"]) + ", k2 = " + fmt(cam["k2"]) + ", p1 = " +
           fmt(cam["p1"]) + ", p2 = " + fmt(cam["p2"]) + ", k3 = " + fmt(cam["k3"]) + ".\n"
           "Distance " + fmt(cam["distance_m"]) + " m, tilt " + fmt(cam["tilt_deg"]) + " deg, horizontal field of view " +
           fmt(cam["hfov_deg"]) + " deg.\n";
}

int runRigSynth(const SynthArgs& a) {
    const std::string base = a.config.empty() ? std::string(defaultConfigText()) : readText(a.config);
    const Config config = a.config.empty() ? defaultConfig() : loadConfig(a.config);
    RigSynthOptions options = rigOptions(a);
    options.width = config.camera.width;
    options.height = config.camera.height;
    RigSession session(config.layout, options);
    const int calibration = session.schedule().performance_start;
    if (!a.frames.empty()) {
        const long long n = parseWhole(a.frames, "--frames", 1, 10'000'000);
        if (n < calibration || n > session.frameCount()) {
            throw Error("--frames " + a.frames + ": this rig session has " + std::to_string(calibration) +
                        " calibration frames and " + std::to_string(session.frameCount()) +
                        " frames in all (longer: --seconds)");
        }
        session.truncate(static_cast<int>(n));
    }
    const fs::path dir(a.out);
    prepareDir(dir);
    const std::string size = std::to_string(options.width) + "x" + std::to_string(options.height);
    const std::string written = withCameraSource(rigConfigText(base, session), "yuyv:frames.yuyv@" + size);
    (void)parseConfig(written, (dir / "facebox.toml").string());  // must be valid
    writeFile(dir / "facebox.toml", written);
    writeFile(dir / "calibration.txt", calibrationArgs(session, session.layout()));
    writeFile(dir / "session.json", rigSessionJson(session).dump(2) + "\n");
    writeFile(dir / "README.md", rigReadme(session));
    Outputs out{dir};
    out.frames = openOut(dir / "frames.yuyv");
    out.weights = openOut(dir / "truth_weights.csv");
    out.markers = openOut(dir / "truth_markers.csv");
    out.visible = openOut(dir / "truth_visible.csv");
    writeFrames(session, session.layout(), out, a.quiet);
    out.close(out.frames, "frames.yuyv");
    out.close(out.weights, "truth_weights.csv");
    out.close(out.markers, "truth_markers.csv");
    out.close(out.visible, "truth_visible.csv");
    std::printf("wrote %d frames (%d calibration, %d performance) of the Face Cap rig to %s\n"
                "model: %s\n",
                session.frameCount(), calibration, session.frameCount() - calibration, dir.c_str(), kRigCredit);
    return kExitOk;
}


// ---- --checkerboard: footage for a lens calibration ------------------------------------------

synth::Checkerboard parseBoard(const std::string& text) {
    const auto x = text.find('x');
    if (x == std::string::npos) throw Error("--checkerboard: expected COLSxROWS inner corners, e.g. 9x6, got '" + text + "'");
    synth::Checkerboard b;
    b.cols = static_cast<int>(parseWhole(text.substr(0, x), "--checkerboard", 2, 100));
    b.rows = static_cast<int>(parseWhole(text.substr(x + 1), "--checkerboard", 2, 100));
    return b;
}

int runCheckerboard(const SynthArgs& a) {
    const Config config = a.config.empty() ? defaultConfig() : loadConfig(a.config);
    const RigSynthOptions o = rigOptions(a);
    synth::RigCamera camera;
    camera.width = config.camera.width;
    camera.height = config.camera.height;
    camera.hfov_deg = o.hfov_deg;
    camera.lens = o.lens;
    const synth::Checkerboard board = parseBoard(a.checkerboard);
    const synth::CheckerboardRenderer renderer(camera, board, o.noise_sigma, o.seed);
    const int frames = a.frames.empty() ? 120 : static_cast<int>(parseWhole(a.frames, "--frames", 1, 100000));
    const double fps = 60.0;
    const fs::path dir(a.out);
    prepareDir(dir);
    const nlohmann::json cam = {{"model", "pinhole, OpenCV distortion on normalised coordinates"},
                                {"width", camera.width}, {"height", camera.height},
                                {"fx", camera.fx()}, {"fy", camera.fx()}, {"cx", camera.cx()}, {"cy", camera.cy()},
                                {"k1", o.lens[0]}, {"k2", o.lens[1]}, {"p1", o.lens[2]}, {"p2", o.lens[3]},
                                {"k3", o.lens[4]}, {"hfov_deg", o.hfov_deg}};
    const nlohmann::json session = {
        {"generator", "facebox synth --checkerboard"},
        {"board", {{"inner_corners", {board.cols, board.rows}}, {"square_mm", board.square_m * 1000.0},
                   {"corner_order", "row by row from the inner corner at the black top-left square"}}},
        {"camera", cam}, {"fps", fps}, {"frames", frames}, {"frames_file", "frames.yuyv"},
        {"pixel_format", "YUYV"}, {"noise_sigma", o.noise_sigma}, {"seed", o.seed}};
    writeFile(dir / "session.json", session.dump(2) + "\n");
    writeFile(dir / "README.md",
              "# A checkerboard session (`facebox synth --checkerboard`)\n\n"
              "A " + std::to_string(board.cols) + "x" + std::to_string(board.rows) + " inner-corner board of " +
                  fmt(board.square_m * 1000.0) + " mm squares moving in front of the camera, for lens calibration.\n"
              "frames.yuyv (YUYV " + std::to_string(camera.width) + "x" + std::to_string(camera.height) + " at 60 fps), "
              "truth_corners.csv (the inner corners' true pixel positions, row by row; pixel centres at integer "
              "coordinates), session.json.\n\n"
              "Camera (OpenCV pinhole): fx = fy = " + fmt(camera.fx()) + ", cx = " + fmt(camera.cx()) + ", cy = " +
                  fmt(camera.cy()) + "; k1 = " + fmt(o.lens[0]) + ", k2 = " + fmt(o.lens[1]) + ", p1 = " +
                  fmt(o.lens[2]) + ", p2 = " + fmt(o.lens[3]) + ", k3 = " + fmt(o.lens[4]) + ".\n");
    Outputs out{dir};
    out.frames = openOut(dir / "frames.yuyv");
    out.markers = openOut(dir / "truth_corners.csv");
    std::fputs("frame,time_s", out.markers);
    for (int j = 0; j < board.rows; ++j) {
        for (int i = 0; i < board.cols; ++i) std::fprintf(out.markers, ",c%d_%d_x,c%d_%d_y", i, j, i, j);
    }
    std::fputs("\n", out.markers);
    std::vector<std::uint8_t> frame(static_cast<std::size_t>(camera.width) * camera.height * 2);
    std::vector<Vec2> corners(static_cast<std::size_t>(board.cols) * board.rows);
    Progress progress("synth", frames, !a.quiet);
    for (int f = 0; f < frames; ++f) {
        renderer.render(f, fps, frame, corners);
        if (std::fwrite(frame.data(), 1, frame.size(), out.frames) != frame.size()) {
            throw Error((dir / "frames.yuyv").string() + ": write failed: " + std::strerror(errno));
        }
        std::fprintf(out.markers, "%d,%.6f", f, f / fps);
        for (const Vec2& c : corners) std::fprintf(out.markers, ",%.4f,%.4f", static_cast<double>(c.x), static_cast<double>(c.y));
        std::fputs("\n", out.markers);
        progress.update(f + 1);
    }
    progress.finish(frames);
    out.close(out.frames, "frames.yuyv");
    out.close(out.markers, "truth_corners.csv");
    std::printf("wrote %d checkerboard frames to %s\n", frames, dir.c_str());
    return kExitOk;
}

int runSynth(const SynthArgs& a) {
    if (!a.checkerboard.empty()) return runCheckerboard(a);
    if (!a.rig.empty()) return runRigSynth(a);
    const std::string text = a.config.empty() ? std::string(defaultConfigText()) : readText(a.config);
    const Config config = a.config.empty() ? defaultConfig() : loadConfig(a.config);
    const Layout& layout = config.layout;
    SynthOptions options;
    options.width = config.camera.width;
    options.height = config.camera.height;
    options.fps = config.camera.fps;
    options.seed = parseSeed(a.seed);
    options.noise_sigma = parseSigma(a.noise);
    const int calibration = SynthSession::calibrationLength(layout, options);
    if (!a.frames.empty()) {
        const long long n = parseWhole(a.frames, "--frames", 1, 10'000'000);
        if (n < calibration) {
            throw Error("--frames " + a.frames + " is shorter than the calibration segment of this "
                        "layout: at least " + std::to_string(calibration) + " frames");
        }
        options.performance_frames = static_cast<int>(n - calibration);
    }
    const fs::path dir(a.out);
    prepareDir(dir);
    SynthSession session(layout, options);
    const std::string size = std::to_string(options.width) + "x" + std::to_string(options.height);
    const std::string source = "yuyv:frames.yuyv@" + size;
    const std::string written = withCameraSource(text, source);
    (void)parseConfig(written, (dir / "facebox.toml").string());  // must still be valid
    writeFile(dir / "facebox.toml", written);
    const std::string cal = calibrationArgs(session, layout);
    writeFile(dir / "calibration.txt", cal);
    writeFile(dir / "session.json",
              sessionJson(session, layout, a.config.empty() ? "built in" : a.config).dump(2) + "\n");
    Outputs out{dir};
    out.frames = openOut(dir / "frames.yuyv");
    out.weights = openOut(dir / "truth_weights.csv");
    out.markers = openOut(dir / "truth_markers.csv");
    writeFrames(session, layout, out, a.quiet);
    out.close(out.frames, "frames.yuyv");
    out.close(out.weights, "truth_weights.csv");
    out.close(out.markers, "truth_markers.csv");
    const std::string d = dir.string();
    const std::string input = "yuyv:" + (dir / "frames.yuyv").string() + "@" + size;
    std::printf("wrote %d frames (%d calibration, %d performance) to %s\n", session.frameCount(),
                calibration, options.performance_frames, d.c_str());
    std::printf("calibrate and replay it with:\n"
                "  facebox calibrate --config %s/facebox.toml --input %s $(cat %s/calibration.txt) "
                "--out %s/profile.json\n"
                "  facebox replay --config %s/facebox.toml --profile %s/profile.json --input %s "
                "--out %s/weights.csv\n",
                d.c_str(), input.c_str(), d.c_str(), d.c_str(), d.c_str(), d.c_str(), input.c_str(),
                d.c_str());
    return kExitOk;
}

}  // namespace

void addSynthCommand(CLI::App& app, int& exit_code) {
    auto args = std::make_shared<SynthArgs>();
    CLI::App* cmd = app.add_subcommand(
        "synth",
        "Write a synthetic session with ground truth (frames, config, calibration ranges, true "
        "weights and marker positions): the generator behind the demo camera.");
    cmd->add_option("--out", args->out, "directory to write (created if missing)")->required();
    cmd->add_option("--frames", args->frames,
                    "total frames: the calibration segment, then a performance (default: "
                    "calibration + 600)");
    cmd->add_option("--seed", args->seed, "random seed: same seed, same session (default 1)");
    cmd->add_option("--noise", args->noise, "sensor noise sigma in 8-bit levels (default 3)");
    cmd->add_option("--config", args->config,
                    "layout and camera size to render (default: the built-in default config)");
    cmd->add_flag("--quiet,-q", args->quiet, "no progress on stderr");
    cmd->add_option("--rig", args->rig,
                    "render a real face rig from DIR instead (rig.json, rig.bin, performance.csv: "
                    "the Face Cap head, Face Cap by Bannaflak, https://www.bannaflak.com/face-cap), "
                    "60 fps; the options below are for --rig only");
    cmd->add_option("--performance", args->performance,
                    "recorded (the rig's performance.csv, resampled), fast (jaw drops of 30+ px a "
                    "frame) or speech (visemes at ~4.5 Hz) (default recorded)");
    cmd->add_option("--speed", args->speed, "performance played this much faster (default 1)");
    cmd->add_option("--seconds", args->seconds,
                    "performance length (default: the recording's / speed; generated: 10 s / speed)");
    cmd->add_option("--distance", args->distance, "camera distance to the face in metres (default 0.27)");
    cmd->add_option("--tilt", args->tilt,
                    "camera pitch in degrees, positive = above the face looking down (default 0)");
    cmd->add_option("--fov", args->fov, "horizontal field of view in degrees (default 70)");
    cmd->add_option("--dot-mm", args->dot_mm, "painted dot diameter in mm (default 3.5)");
    cmd->add_option("--exposure", args->exposure,
                    "motion blur: shutter open for this fraction of a frame period (default 0)");
    cmd->add_option("--blur-samples", args->blur_samples, "renders averaged over the exposure (default 5)");
    cmd->add_option("--drift", args->drift, "slow brightness drift amplitude, 0.2 = +-20 % (default 0)");
    cmd->add_option("--white-balance", args->white_balance,
                    "slow white-balance shift amplitude: R x (1 + s), B x (1 - s) (default 0)");
    cmd->add_option("--lens", args->lens, "lens distortion k1,k2,p1,p2,k3 (OpenCV pinhole; default none)");
    cmd->add_option("--slip-px", args->slip_px, "slow helmet slip, translation amplitude in px (default 0)");
    cmd->add_option("--slip-deg", args->slip_deg, "slow helmet slip, rotation amplitude in degrees (default 0)");
    cmd->add_option("--checkerboard", args->checkerboard,
                    "render a moving checkerboard of COLSxROWS inner corners (e.g. 9x6, 20 mm squares) "
                    "through the rig synth's camera (--fov, --lens, --noise, --frames, default 120) "
                    "instead of a face: footage for lens calibration, with truth_corners.csv");
    cmd->add_option("--rest-frames", args->rest_frames, "calibration segment: rest frames (default 40)");
    cmd->add_option("--ramp-frames", args->ramp_frames, "calibration segment: frames of each ramp (default 16)");
    cmd->add_option("--hold-frames", args->hold_frames, "calibration segment: frames of each hold (default 24)");
    cmd->callback([args, &exit_code] { exit_code = runSynth(*args); });
}

}  // namespace facebox
