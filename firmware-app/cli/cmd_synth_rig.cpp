// `facebox synth --rig DIR` and `facebox synth --checkerboard COLSxROWS` (synth_cli.hpp):
// the real-rig synth (hal/synth/rig_session.hpp; the Face Cap head, Face Cap by Bannaflak,
// https://www.bannaflak.com/face-cap) writes the built-in synth's files plus truth_visible.csv
// and README.md; the checkerboard writes footage for lens calibration. docs/SYNTH.md.
#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <sstream>
#include <tuple>

#include "firmware-app/cli/commands.hpp"
#include "firmware-app/config/config.hpp"
#include "firmware-app/config/default_config.hpp"
#include "firmware-app/cli/synth_cli.hpp"
#include "hal/lens.hpp"
#include "hal/synth/checkerboard.hpp"

namespace facebox::synth_cli {
namespace {

// ---- --rig: the real-rig synth ---------------------------------------------------------------

constexpr const char* kRigCredit = "Face Cap by Bannaflak (https://www.bannaflak.com/face-cap)";

std::string fmt(double v) {
    char b[64];
    std::snprintf(b, sizeof b, "%.6g", v);
    return b;
}

// The config text with `key = value` in [camera] replaced (the default config has every key).
std::string withCameraKey(const std::string& text, const std::string& key,
                          const std::string& value) {
    std::istringstream in(text);
    std::string out;
    std::string l;
    bool in_camera = false;
    while (std::getline(in, l)) {
        const auto first = l.find_first_not_of(" \t");
        const std::string_view trimmed =
            first == std::string::npos ? std::string_view() : std::string_view(l).substr(first);
        if (!trimmed.empty() && trimmed.front() == '[')
            in_camera = trimmed.rfind("[camera]", 0) == 0;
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
std::string layoutToml(const RigSession& session, bool rigid) {
    const Layout& l = session.layout();
    std::string t =
        "# "
        "=========================================================================================="
        "===\n"
        "# THE DOT LAYOUT, painted on the Face Cap rig by `facebox synth --rig`\n"
        "# Model: " +
        std::string(kRigCredit) +
        "\n"
        "# The default layout's dots (names, colours, windows, regions) on the rig's vertices of "
        "the\n"
        "# same names; `at` is each dot's projection at rest; influences split a pose between its\n"
        "# blendshapes by the image motion each morph target gives each dot (docs/SYNTH.md).\n"
        "# "
        "=========================================================================================="
        "===\n";
    for (std::size_t m = 0; m < l.markers.size(); ++m) {
        const MarkerDef& d = l.markers[m];
        t += "\n[[marker]]  # rig vertex " + std::to_string(session.dotVertices()[m]) +
             "\nname = \"" + d.name + "\"\ncolor = \"" +
             (d.color == MarkerColor::Blue ? "blue" : "green") + "\"\nat = [" + fmt(d.at.x) + ", " +
             fmt(d.at.y) + "]\nwindow = [" + std::to_string(d.window_w) + ", " +
             std::to_string(d.window_h) + "]\nregion = \"" + l.regions[d.region] + "\"\n";
        if (!rigid) continue;
        for (const synth::RigDot& dot : synth::rigDots()) {
            if (dot.rigid && d.name == dot.marker) t += "rigid = true\n";
        }
    }
    for (const EyeDef& e : l.eyes) {
        t += std::string("\n[[eye]]  # window centred on the rig's eye opening at rest\nside = \"") +
             (e.side == EyeSide::Left ? "left" : "right") + "\"\nanchors = [";
        for (std::size_t k = 0; k < e.anchors.size(); ++k) {
            t += (k > 0 ? ", \"" : "\"") + l.markers[static_cast<std::size_t>(e.anchors[k])].name +
                 "\"";
        }
        t += "]\noffset = [" + fmt(e.offset.x) + ", " + fmt(e.offset.y) + "]\nsize = [" +
             std::to_string(e.window_w) + ", " + std::to_string(e.window_h) + "]\n";
    }
    for (const GroupDef& g : l.groups) {
        t += "\n[[group]]\nname = \"" + g.name + "\"\nregion = \"" + l.regions[g.region] + "\"\n";
    }
    for (const BlendshapeDef& b : l.blendshapes) {
        t += "\n[[blendshape]]\nname = \"" + b.name + "\"\ngroup = \"" + l.groups[b.group].name +
             "\"\n";
        const std::vector<int> region = l.regionMarkers(l.groups[b.group].region);
        const bool all_one = std::all_of(region.begin(), region.end(),
                                         [&](int m) { return b.influence[m] == 1.0F; });
        if (all_one) continue;
        t += "[blendshape.influence]\n";
        for (const int m : region) {
            if (b.influence[m] > 0.0F) t += l.markers[m].name + " = " + fmt(b.influence[m]) + "\n";
        }
    }
    return t;
}

// With --lens, the camera's [camera.lens] (its true intrinsics and distortion, as `facebox
// lens` would measure them), so that calibrate and replay undistort; commented out with
// --lens-uncorrected (to measure what the lens costs uncorrected). Empty without --lens.
std::string lensBlock(const RigSession& session, bool commented) {
    const RigSynthOptions& o = session.options();
    if (std::all_of(o.lens.begin(), o.lens.end(), [](double k) { return k == 0.0; })) return "";
    const auto k = session.intrinsics();
    LensConfig lens;
    lens.fx = lens.fy = k[0];
    lens.cx = k[1];
    lens.cy = k[2];
    std::tie(lens.k1, lens.k2, lens.p1, lens.p2, lens.k3) =
        std::tie(o.lens[0], o.lens[1], o.lens[2], o.lens[3], o.lens[4]);
    std::string t = std::string("\n# The rig synth's lens (--lens)") +
                    (commented ? ", left uncorrected (--lens-uncorrected)" : "") + "\n";
    std::istringstream in(lensToml(lens));
    std::string l;
    while (std::getline(in, l)) t += (commented ? "# " : "") + l + "\n";
    return t + "\n";
}

// The default config's settings (everything before its dot layout), the camera set to the
// rig synth's size and rate, then the rig layout.
std::string rigConfigText(const std::string& base, const RigSession& session,
                          bool lens_uncorrected, bool rigid) {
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
    return head + lensBlock(session, lens_uncorrected) + layoutToml(session, rigid);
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
        throw Error("--performance: expected recorded, fast or speech, got '" + a.performance +
                    "'");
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
    o.gain = parseNumber(a.gain, "--gain", 0.1, 2.0);
    o.lens = parseLens(a.lens);
    o.slip_px = parseNumber(a.slip_px, "--slip-px", 0.0, 200.0);
    o.slip_deg = parseNumber(a.slip_deg, "--slip-deg", 0.0, 45.0);
    o.performance_seconds = parseNumber(a.seconds, "--seconds", 0.0, 3600.0);
    o.all_targets = a.all_targets;
    o.rest_frames = static_cast<int>(parseWhole(a.rest_frames, "--rest-frames", 1, 100000));
    o.ramp_frames = static_cast<int>(parseWhole(a.ramp_frames, "--ramp-frames", 0, 100000));
    o.hold_frames = static_cast<int>(parseWhole(a.hold_frames, "--hold-frames", 1, 100000));
    return o;
}

nlohmann::json rigCamera(const RigSession& s) {
    const RigSynthOptions& o = s.options();
    const auto k = s.intrinsics();
    return {{"model", "pinhole, OpenCV distortion on normalised coordinates, then helmet slip"},
            {"fx", k[0]},
            {"fy", k[0]},
            {"cx", k[1]},
            {"cy", k[2]},
            {"k1", o.lens[0]},
            {"k2", o.lens[1]},
            {"p1", o.lens[2]},
            {"p2", o.lens[3]},
            {"k3", o.lens[4]},
            {"distance_m", o.distance_m},
            {"tilt_deg", o.tilt_deg},
            {"hfov_deg", o.hfov_deg}};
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
    nlohmann::json eye_steps = nlohmann::json::object();
    for (std::size_t k = 0; k < sc.eye_steps.size(); ++k) {
        eye_steps[eyeStepName(static_cast<EyeStep>(k))] = {sc.eye_steps[k].first,
                                                           sc.eye_steps[k].last};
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
         {{"width", o.width},
          {"height", o.height},
          {"fps", o.fps},
          {"seed", o.seed},
          {"noise_sigma", o.noise_sigma},
          {"performance", perf},
          {"speed", o.speed},
          {"dot_diameter_mm", o.dot_diameter_mm},
          {"exposure", o.exposure},
          {"blur_samples", o.blur_samples},
          {"drift", o.drift},
          {"white_balance", o.white_balance},
          {"gain", o.gain},
          {"slip_px", o.slip_px},
          {"slip_deg", o.slip_deg},
          {"all_targets", o.all_targets},
          {"rest_frames", o.rest_frames},
          {"ramp_frames", o.ramp_frames},
          {"hold_frames", o.hold_frames},
          {"eyes", o.eyes},
          {"look_side_deg", o.look_side_deg},
          {"look_up_deg", o.look_up_deg},
          {"look_down_deg", o.look_down_deg}}},
        {"camera", rigCamera(s)},
        {"schedule",
         {{"rest", {sc.rest.first, sc.rest.last}},
          {"groups", groups},
          {"eye_steps", eye_steps},
          {"performance_start", sc.performance_start},
          {"total_frames", sc.total_frames}}},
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
           "Rendered from the Face Cap head: **" +
           std::string(kRigCredit) +
           "**. Its author allows use\n"
           "with credit; keep this credit line with these files. It is not covered by facebox's "
           "licence.\n\n"
           "Files: frames.yuyv (YUYV " +
           std::to_string(s.options().width) + "x" + std::to_string(s.options().height) + " at " +
           fmt(s.options().fps) +
           " fps), facebox.toml, calibration.txt, truth_weights.csv,\n"
           "truth_markers.csv (pixel centres at integer coordinates, x right, y down; lens "
           "distortion and\n"
           "slip included), truth_visible.csv (1 = the dot is seen), truth_eyes.csv (the 14 "
           "ARKit eye channels\n"
           "= the rig's eye targets' weights, each eye's yaw and pitch in radians, the pupil's "
           "pixel and the lids\n"
           "as rendered: the eyeball's rows in the pupil's column, NaN when closed), session.json (options, schedule, camera, the rig "
           "vertex of each dot).\n"
           "The rig has no eyeballs: a 12 mm sphere is rendered behind each eye opening.\n\n"
           "Camera (OpenCV pinhole): fx = fy = " +
           fmt(cam["fx"]) + ", cx = " + fmt(cam["cx"]) + ", cy = " + fmt(cam["cy"]) +
           "; distortion k1 = " + fmt(cam["k1"]) + ", k2 = " + fmt(cam["k2"]) +
           ", p1 = " + fmt(cam["p1"]) + ", p2 = " + fmt(cam["p2"]) + ", k3 = " + fmt(cam["k3"]) +
           ".\n"
           "Distance " +
           fmt(cam["distance_m"]) + " m, tilt " + fmt(cam["tilt_deg"]) +
           " deg, horizontal field of view " + fmt(cam["hfov_deg"]) + " deg.\n";
}

int rigSynth(const SynthArgs& a) {
    const std::string base =
        a.config.empty() ? std::string(defaultConfigText()) : readText(a.config);
    const Config config = a.config.empty() ? defaultConfig() : loadConfig(a.config);
    RigSynthOptions options = rigOptions(a);
    options.width = config.camera.width;
    options.height = config.camera.height;
    // The eye steps look at the config's calibration marks.
    options.look_side_deg = config.pipeline.eyes.look_side_deg;
    options.look_up_deg = config.pipeline.eyes.look_up_deg;
    options.look_down_deg = config.pipeline.eyes.look_down_deg;
    RigSession session(config.layout, options);
    const int calibration = session.schedule().performance_start;
    if (!a.frames.empty()) {
        const long long n = parseWhole(a.frames, "--frames", 1, 10'000'000);
        if (n < calibration || n > session.frameCount()) {
            throw Error("--frames " + a.frames + ": this rig session has " +
                        std::to_string(calibration) + " calibration frames and " +
                        std::to_string(session.frameCount()) +
                        " frames in all (longer: --seconds)");
        }
        session.truncate(static_cast<int>(n));
    }
    const fs::path dir(a.out);
    prepareDir(dir);
    const std::string size = std::to_string(options.width) + "x" + std::to_string(options.height);
    const std::string written =
        withCameraSource(rigConfigText(base, session, a.lens_uncorrected,
                                       a.rigid || options.slip_px > 0.0 || options.slip_deg > 0.0),
                         "yuyv:frames.yuyv@" + size);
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
    out.eyes = openOut(dir / "truth_eyes.csv");
    writeEyeTruth(session, out.eyes);
    out.close(out.eyes, "truth_eyes.csv");
    std::printf(
        "wrote %d frames (%d calibration, %d performance) of the Face Cap rig to %s\n"
        "model: %s\n",
        session.frameCount(), calibration, session.frameCount() - calibration, dir.c_str(),
        kRigCredit);
    return kExitOk;
}

// ---- --checkerboard: footage for a lens calibration ------------------------------------------

synth::Checkerboard parseBoard(const std::string& text) {
    const auto x = text.find('x');
    if (x == std::string::npos)
        throw Error("--checkerboard: expected COLSxROWS inner corners, e.g. 9x6, got '" + text +
                    "'");
    synth::Checkerboard b;
    b.cols = static_cast<int>(parseWhole(text.substr(0, x), "--checkerboard", 2, 100));
    b.rows = static_cast<int>(parseWhole(text.substr(x + 1), "--checkerboard", 2, 100));
    return b;
}

int checkerboard(const SynthArgs& a) {
    const Config config = a.config.empty() ? defaultConfig() : loadConfig(a.config);
    const RigSynthOptions o = rigOptions(a);
    synth::RigCamera camera;
    camera.width = config.camera.width;
    camera.height = config.camera.height;
    camera.hfov_deg = o.hfov_deg;
    camera.lens = o.lens;
    const synth::Checkerboard board = parseBoard(a.checkerboard);
    const synth::CheckerboardRenderer renderer(camera, board, o.noise_sigma, o.seed);
    const int frames =
        a.frames.empty() ? 120 : static_cast<int>(parseWhole(a.frames, "--frames", 1, 100000));
    const double fps = 60.0;
    const fs::path dir(a.out);
    prepareDir(dir);
    const nlohmann::json cam = {{"model", "pinhole, OpenCV distortion on normalised coordinates"},
                                {"width", camera.width},
                                {"height", camera.height},
                                {"fx", camera.fx()},
                                {"fy", camera.fx()},
                                {"cx", camera.cx()},
                                {"cy", camera.cy()},
                                {"k1", o.lens[0]},
                                {"k2", o.lens[1]},
                                {"p1", o.lens[2]},
                                {"p2", o.lens[3]},
                                {"k3", o.lens[4]},
                                {"hfov_deg", o.hfov_deg}};
    const nlohmann::json session = {
        {"generator", "facebox synth --checkerboard"},
        {"board",
         {{"inner_corners", {board.cols, board.rows}},
          {"square_mm", board.square_m * 1000.0},
          {"corner_order", "row by row from the inner corner at the black top-left square"}}},
        {"camera", cam},
        {"fps", fps},
        {"frames", frames},
        {"frames_file", "frames.yuyv"},
        {"pixel_format", "YUYV"},
        {"noise_sigma", o.noise_sigma},
        {"seed", o.seed}};
    writeFile(dir / "session.json", session.dump(2) + "\n");
    writeFile(dir / "README.md",
              "# A checkerboard session (`facebox synth --checkerboard`)\n\n"
              "A " +
                  std::to_string(board.cols) + "x" + std::to_string(board.rows) +
                  " inner-corner board of " + fmt(board.square_m * 1000.0) +
                  " mm squares moving in front of the camera, for lens calibration.\n"
                  "frames.yuyv (YUYV " +
                  std::to_string(camera.width) + "x" + std::to_string(camera.height) +
                  " at 60 fps), "
                  "truth_corners.csv (the inner corners' true pixel positions, row by row; pixel "
                  "centres at integer "
                  "coordinates), session.json.\n\n"
                  "Camera (OpenCV pinhole): fx = fy = " +
                  fmt(camera.fx()) + ", cx = " + fmt(camera.cx()) + ", cy = " + fmt(camera.cy()) +
                  "; k1 = " + fmt(o.lens[0]) + ", k2 = " + fmt(o.lens[1]) + ", p1 = " +
                  fmt(o.lens[2]) + ", p2 = " + fmt(o.lens[3]) + ", k3 = " + fmt(o.lens[4]) + ".\n");
    Outputs out{dir};
    out.frames = openOut(dir / "frames.yuyv");
    out.markers = openOut(dir / "truth_corners.csv");
    std::fputs("frame,time_s", out.markers);
    for (int j = 0; j < board.rows; ++j) {
        for (int i = 0; i < board.cols; ++i)
            std::fprintf(out.markers, ",c%d_%d_x,c%d_%d_y", i, j, i, j);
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
        for (const Vec2& c : corners)
            std::fprintf(out.markers, ",%.4f,%.4f", static_cast<double>(c.x),
                         static_cast<double>(c.y));
        std::fputs("\n", out.markers);
        progress.update(f + 1);
    }
    progress.finish(frames);
    out.close(out.frames, "frames.yuyv");
    out.close(out.markers, "truth_corners.csv");
    std::printf("wrote %d checkerboard frames to %s\n", frames, dir.c_str());
    return kExitOk;
}

}  // namespace

int runRigSynth(const SynthArgs& a) {
    return rigSynth(a);
}
int runCheckerboard(const SynthArgs& a) {
    return checkerboard(a);
}

}  // namespace facebox::synth_cli
