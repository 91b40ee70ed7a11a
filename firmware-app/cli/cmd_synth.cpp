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
// calibrate arguments, one per line), truth_weights.csv, truth_markers.csv, truth_eyes.csv (the
// eyes' ARKit channels, angles, and pupils and lids in the picture), session.json.
//
// `--rig DIR` renders a real face rig instead (hal/synth/rig_session.hpp; the Face Cap head,
// Face Cap by Bannaflak, https://www.bannaflak.com/face-cap) at 60 fps, and writes the same
// files plus truth_visible.csv (1 where a dot is seen) and README.md (the rig's credit, the
// camera and its lens). The config holds the default layout's markers placed on the rig.
#include <nlohmann/json.hpp>

#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "firmware-app/cli/commands.hpp"
#include "firmware-app/config/config.hpp"
#include "firmware-app/config/default_config.hpp"
#include "firmware-app/cli/synth_cli.hpp"
#include "hal/synth/session.hpp"
#include "pipeline/error.hpp"

namespace facebox {
namespace {

using namespace synth_cli;  // NOLINT(google-build-using-namespace): this command's own helpers

nlohmann::json sessionJson(const SynthSession& session, const Layout& layout,
                           const std::string& config_from) {
    const SynthOptions& o = session.options();
    const SynthSchedule& s = session.schedule();
    nlohmann::json groups = nlohmann::json::object();
    for (std::size_t g = 0; g < layout.groups.size(); ++g) {
        groups[layout.groups[g].name] = {s.groups[g].first, s.groups[g].last};
    }
    nlohmann::json eye_steps = nlohmann::json::object();
    for (std::size_t k = 0; k < s.eye_steps.size(); ++k) {
        eye_steps[eyeStepName(static_cast<EyeStep>(k))] = {s.eye_steps[k].first, s.eye_steps[k].last};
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
          {"eye_steps", eye_steps}, {"performance_start", s.performance_start}, {"total_frames", s.total_frames}}},
        {"frames_file", "frames.yuyv"},
        {"pixel_format", "YUYV"},
        {"blendshapes", blendshapes},
        {"markers", markers},
    };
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
    // The eye steps look at the config's calibration marks.
    options.look_side_deg = config.pipeline.eyes.look_side_deg;
    options.look_up_deg = config.pipeline.eyes.look_up_deg;
    options.look_down_deg = config.pipeline.eyes.look_down_deg;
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
    out.eyes = openOut(dir / "truth_eyes.csv");
    writeEyeTruth(session, out.eyes);
    out.close(out.eyes, "truth_eyes.csv");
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
    cmd->add_option("--gain", args->gain,
                    "constant exposure gain under the drift, 0.6 = a darker picture (default 1)");
    cmd->add_option("--lens", args->lens,
                    "lens distortion k1,k2,p1,p2,k3 (OpenCV pinhole; default none); the rig's "
                    "facebox.toml gets the matching [camera.lens]");
    cmd->add_flag("--lens-uncorrected", args->lens_uncorrected,
                  "with --lens: the [camera.lens] block commented out (the lens uncorrected)");
    cmd->add_option("--slip-px", args->slip_px, "slow helmet slip, translation amplitude in px (default 0)");
    cmd->add_option("--slip-deg", args->slip_deg, "slow helmet slip, rotation amplitude in degrees (default 0)");
    cmd->add_flag("--rigid", args->rigid,
                  "mark the rig's two rigid dots (forehead_c, nose_bridge) `rigid = true` in its "
                  "facebox.toml, so the slip is removed (always with --slip-px / --slip-deg)");
    cmd->add_flag("--all-targets", args->all_targets,
                  "drive all 52 morph targets from the performance, not only the layout's "
                  "blendshapes' (blinks, mouthClose, ...: motion the layout cannot explain)");
    cmd->add_option("--checkerboard", args->checkerboard,
                    "render a moving checkerboard of COLSxROWS inner corners (e.g. 9x6, 20 mm squares) "
                    "through the rig synth's camera (--fov, --lens, --noise, --frames, default 120) "
                    "instead of a face: footage for lens calibration, with truth_corners.csv");
    cmd->add_option("--rest-frames", args->rest_frames, "calibration segment: rest frames (default 40)");
    cmd->add_option("--ramp-frames", args->ramp_frames, "calibration segment: frames of each ramp (default 16)");
    cmd->add_option("--hold-frames", args->hold_frames, "calibration segment: frames of each hold (default 24)");
    cmd->callback([args, cmd, &exit_code] {
        // Options of the rig synth are refused without --rig (or --checkerboard, which takes
        // the camera's), rather than silently ignored by the built-in synth.
        if (args->rig.empty() && args->checkerboard.empty()) {
            for (const char* o : {"--performance", "--speed", "--seconds", "--distance", "--tilt",
                                  "--fov", "--dot-mm", "--exposure", "--blur-samples", "--drift",
                                  "--white-balance", "--gain", "--lens", "--lens-uncorrected", "--slip-px", "--slip-deg",
                                  "--rigid", "--all-targets", "--rest-frames", "--ramp-frames",
                                  "--hold-frames"}) {
                if (cmd->count(o) > 0) {
                    throw Error(std::string(o) + " is an option of the rig synth: add --rig DIR");
                }
            }
        }
        exit_code = runSynth(*args);
    });
}

}  // namespace facebox
