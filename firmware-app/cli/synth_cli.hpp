// Shared pieces of `facebox synth` (cmd_synth.cpp: the built-in synth; cmd_synth_rig.cpp: the
// rig synth and the checkerboard): the options as text, their parsers (a bad value is a
// one-line facebox::Error naming the option), and the writers of the session files.
#pragma once

#include <array>
#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <span>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include "firmware-app/cli/progress.hpp"
#include "hal/synth/rig_session.hpp"
#include "hal/synth/session.hpp"
#include "pipeline/eye_solver.hpp"
#include "pipeline/error.hpp"
#include "pipeline/layout.hpp"

namespace facebox::synth_cli {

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
    std::string gain = "1";
    std::string lens;
    bool lens_uncorrected = false;  // --lens without [camera.lens] in the written config
    std::string slip_px = "0";
    std::string slip_deg = "0";
    bool rigid = false;  // mark the rig's rigid dots `rigid = true` (always with a slip)
    std::string seconds = "0";
    std::string rest_frames = "40";
    std::string ramp_frames = "16";
    std::string hold_frames = "24";
    std::string checkerboard;  // "9x6": a checkerboard session instead of a face
    bool all_targets = false;
};

double parseNumber(const std::string& text, const char* option, double min, double max);
long long parseWhole(const std::string& text, const char* option, long long min, long long max);
std::uint64_t parseSeed(const std::string& text);
double parseSigma(const std::string& text);
std::string readText(const std::string& path);
// True if a (left-trimmed) TOML line assigns `key`: key, optional blanks, '='.
bool assigns(std::string_view line, std::string_view key);
// The config text with [camera] source replaced (or added), other lines untouched.
std::string withCameraSource(const std::string& text, const std::string& source);
void writeFile(const fs::path& path, const std::string& text);
std::FILE* openOut(const fs::path& path);
void prepareDir(const fs::path& dir);

struct Outputs {
    fs::path dir;
    std::FILE* frames = nullptr;
    std::FILE* weights = nullptr;
    std::FILE* markers = nullptr;
    std::FILE* visible = nullptr;
    std::FILE* eyes = nullptr;  // truth_eyes.csv (writeEyeTruth)
    ~Outputs() {
        for (std::FILE* f : {frames, weights, markers, visible, eyes}) {
            if (f != nullptr) std::fclose(f);
        }
    }
    void close(std::FILE*& f, const char* name) const {
        const bool bad = std::ferror(f) != 0;
        const bool failed = std::fclose(f) != 0;
        f = nullptr;
        if (bad || failed)
            throw Error((dir / name).string() + ": write failed: " + std::strerror(errno));
    }
};

void writeHeaders(const Layout& layout, Outputs& o);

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
            throw Error((o.dir / "frames.yuyv").string() +
                        ": write failed: " + std::strerror(errno));
        }
        session.truth(f, weights, markers);
        const double t = f / opt.fps;
        std::fprintf(o.weights, "%d,%.6f", f, t);
        for (const float w : weights) std::fprintf(o.weights, ",%.6f", static_cast<double>(w));
        std::fputs("\n", o.weights);
        std::fprintf(o.markers, "%d,%.6f", f, t);
        for (const Vec2& p : markers) {
            std::fprintf(o.markers, ",%.4f,%.4f", static_cast<double>(p.x),
                         static_cast<double>(p.y));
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
    std::string text =
        "--rest " + std::to_string(s.rest.first) + "-" + std::to_string(s.rest.last) + "\n";
    for (std::size_t g = 0; g < layout.groups.size(); ++g) {
        text += "--pose " + layout.groups[g].name + "=" + std::to_string(s.groups[g].first) + "-" +
                std::to_string(s.groups[g].last) + "\n";
    }
    for (std::size_t k = 0; k < s.eye_steps.size(); ++k) {
        text += std::string("--pose ") + eyeStepName(static_cast<EyeStep>(k)) + "=" +
                std::to_string(s.eye_steps[k].first) + "-" + std::to_string(s.eye_steps[k].last) +
                "\n";
    }
    return text;
}

// truth_eyes.csv: per frame the 14 ARKit eye channels, each eye's yaw and pitch (radians; yaw
// > 0 toward the picture's +x, the actor's left; pitch > 0 up) and where the renderer put each
// pupil and lid (frame pixels; the upper lid's edge, below its lashes; NaN where the session
// does not know it: the rig's lids of a closed eye). Left is the actor's. The channels: the built-in synth's
// are synth::eyeChannels() of its state, the rig's its eye targets' weights.
template <class Session>
void writeEyeTruth(const Session& session, std::FILE* f) {
    std::fputs("frame,time_s", f);
    for (const char* name : synth::kEyeChannelNames) std::fprintf(f, ",%s", name);
    std::fputs(",leftEyeYaw,leftEyePitch,rightEyeYaw,rightEyePitch", f);
    for (const char* side : {"left", "right"}) {
        std::fprintf(f, ",%s_pupil_x,%s_pupil_y,%s_upper_lid,%s_lower_lid", side, side, side, side);
    }
    std::fputs("\n", f);
    const double fps = session.options().fps;
    for (int i = 0; i < session.frameCount(); ++i) {
        const synth::EyePair& eyes = session.eyes(i);
        std::fprintf(f, "%d,%.6f", i, i / fps);
        std::array<float, synth::kEyeChannelCount> channels{};
        if constexpr (std::is_same_v<Session, RigSession>) {
            channels = session.eyeChannels(i);
        } else {
            channels = synth::eyeChannels(eyes);
        }
        for (const float c : channels) std::fprintf(f, ",%.6f", static_cast<double>(c));
        for (const synth::EyeState& e : eyes.eye) {
            std::fprintf(f, ",%.6f,%.6f", static_cast<double>(e.yaw), static_cast<double>(e.pitch));
        }
        for (const synth::EyeSide side : {synth::EyeSide::Left, synth::EyeSide::Right}) {
            const synth::EyeTruth t = session.eyeTruth(i, side);
            std::fprintf(f, ",%.4f,%.4f,%.4f,%.4f", static_cast<double>(t.pupil.x),
                         static_cast<double>(t.pupil.y), static_cast<double>(t.upper_lid),
                         static_cast<double>(t.lower_lid));
        }
        std::fputs("\n", f);
    }
}

// `--rig` and `--checkerboard` (cmd_synth_rig.cpp).
int runRigSynth(const SynthArgs& a);
int runCheckerboard(const SynthArgs& a);

}  // namespace facebox::synth_cli
