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
#include <nlohmann/json.hpp>

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "firmware-app/commands.hpp"
#include "firmware-app/config.hpp"
#include "firmware-app/default_config.hpp"
#include "firmware-app/progress.hpp"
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
};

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
    ~Outputs() {
        for (std::FILE* f : {frames, weights, markers}) {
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

// Renders every frame into frames.yuyv and writes both truth tables.
void writeFrames(SynthSession& session, const Layout& layout, Outputs& o, bool quiet) {
    const SynthOptions& opt = session.options();
    std::vector<std::uint8_t> frame(static_cast<std::size_t>(opt.width) * opt.height * 2);
    std::vector<float> weights(layout.blendshapes.size());
    std::vector<Vec2> markers(layout.markers.size());
    writeHeaders(layout, o);
    Progress progress("synth", session.frameCount(), !quiet);
    for (int f = 0; f < session.frameCount(); ++f) {
        session.render(f, frame);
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
        progress.update(f + 1);
    }
    progress.finish(session.frameCount());
}

std::string calibrationArgs(const SynthSession& session, const Layout& layout) {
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

int runSynth(const SynthArgs& a) {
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
    cmd->callback([args, &exit_code] { exit_code = runSynth(*args); });
}

}  // namespace facebox
