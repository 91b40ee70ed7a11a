// Keying under changing light, on the rig synth (Face Cap by Bannaflak,
// https://www.bannaflak.com/face-cap): a short clip is rendered in-process with a brightness
// drift, a white-balance shift or a darker exposure, tracked by the Tracker alone (no profile:
// this measures the key, not the model) from the layout's rest positions, and every marker's
// centre compared with its truth on the frames where its dot is visible. Issue 12 item 5.
// FACEBOX_LIGHT_CASES="gain=0.5,drift=0.35,wb=0.1,key=window-luma;..." measures other cases
// (figures printed per marker with FACEBOX_LIGHT_VERBOSE=1); the rig folder is FACEBOX_RIG_DIR,
// else ../shared/data/facecap beside the source tree; tests skip when it is missing.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "../support/rig_dir.hpp"
#include "firmware-app/config/default_config.hpp"
#include "hal/synth/rig_session.hpp"
#include "pipeline/tracker.hpp"
#include "../support/sanitizers.hpp"

namespace facebox {
namespace {

using testing::rigDir;

struct LightCase {
    double gain = 1.0;
    double drift = 0.0;
    double wb = 0.0;
    KeyMode key = KeyMode::Chroma;
    float reference = 0.5F;  // key_reference_luma
    double seconds = 1.2;
    int frames = 0;  // track only the first frames (0: all)
    std::uint64_t seed = 1;
};

std::string describe(const LightCase& c) {
    std::ostringstream s;
    s << "gain " << c.gain << ", drift " << c.drift << ", white balance " << c.wb << ", key "
      << (c.key == KeyMode::Chroma ? "chroma" : "window-luma") << " (reference "
      << c.reference << "), seed " << c.seed;
    return s.str();
}

struct TrackFigures {
    int frames = 0;
    int marker_frames = 0;    // visible marker-frames
    int lost = 0;             // ... flagged lost
    int off = 0;              // ... tracked more than 5 px from the truth
    int frames_with_lost = 0; // frames with a visible dot lost
    double rmse = 0.0;        // px, tracked and within 5 px of the truth
    std::vector<double> marker_rmse;
    std::vector<int> marker_lost;
    double mean_mass = 0.0;   // keyed mass of the tracked markers
};

TrackFigures trackClip(const LightCase& c) {
    RigSynthOptions o;
    o.rig_dir = rigDir();
    o.rest_frames = 8;
    o.ramp_frames = 6;
    o.hold_frames = 6;
    o.performance_seconds = c.seconds;
    o.gain = c.gain;
    o.drift = c.drift;
    o.white_balance = c.wb;
    o.seed = c.seed;
    RigSession session(defaultConfig().layout, o);
    const Layout& layout = session.layout();
    TrackingParams params = defaultConfig().pipeline.tracking;
    params.key = c.key;
    params.key_reference_luma = c.reference;
    Tracker tracker(layout, params);
    const std::size_t n = layout.markers.size();
    std::vector<Vec2> start(n);
    for (std::size_t i = 0; i < n; ++i) start[i] = layout.markers[i].at;
    tracker.reset(start);
    const int w = o.width;
    const int h = o.height;
    std::vector<std::uint8_t> yuyv(static_cast<std::size_t>(w) * h * 2);
    std::vector<std::uint8_t> visible(n);
    std::vector<float> weights(layout.blendshapes.size());
    std::vector<Vec2> truth(n);
    std::vector<MarkerObservation> obs(n);
    TrackFigures f;
    f.marker_rmse.assign(n, 0.0);
    f.marker_lost.assign(n, 0);
    std::vector<int> counted(n, 0);
    double se = 0.0, mass = 0.0;
    int good = 0;
    const int count = c.frames > 0 ? std::min(c.frames, session.frameCount()) : session.frameCount();
    for (int k = 0; k < count; ++k) {
        session.render(k, yuyv, visible);
        session.truth(k, weights, truth);
        FrameView frame;
        frame.format = PixelFormat::Yuyv;
        frame.width = w;
        frame.height = h;
        frame.plane[0] = yuyv.data();
        frame.stride[0] = 2 * w;
        tracker.track(frame, obs);
        ++f.frames;
        bool any = false;
        for (std::size_t i = 0; i < n; ++i) {
            if (visible[i] == 0) continue;
            ++f.marker_frames;
            if (obs[i].lost) {
                ++f.lost;
                ++f.marker_lost[i];
                any = true;
                continue;
            }
            const double dx = obs[i].pos.x - truth[i].x;
            const double dy = obs[i].pos.y - truth[i].y;
            const double e2 = dx * dx + dy * dy;
            if (e2 > 25.0) {
                ++f.off;
                continue;
            }
            se += e2;
            f.marker_rmse[i] += e2;
            ++counted[i];
            mass += obs[i].mass;
            ++good;
        }
        f.frames_with_lost += any ? 1 : 0;
    }
    f.rmse = good > 0 ? std::sqrt(se / good) : 0.0;
    f.mean_mass = good > 0 ? mass / good : 0.0;
    for (std::size_t i = 0; i < n; ++i) {
        f.marker_rmse[i] = counted[i] > 0 ? std::sqrt(f.marker_rmse[i] / counted[i]) : 0.0;
    }
    std::cout << "lighting clip (" << describe(c) << "): " << f.frames << " frames, "
              << f.marker_frames << " visible marker-frames, lost " << f.lost << " ("
              << f.frames_with_lost << " frames with a visible dot lost), off its dot " << f.off
              << ", centre RMSE " << f.rmse << " px, mean keyed mass " << f.mean_mass << "\n";
    if (std::getenv("FACEBOX_LIGHT_VERBOSE") != nullptr) {
        for (std::size_t i = 0; i < n; ++i) {
            std::cout << "  " << layout.markers[i].name << ": RMSE " << f.marker_rmse[i]
                      << " px, lost " << f.marker_lost[i] << "\n";
        }
    }
    return f;
}

// "gain=0.5,drift=0.35,wb=0.1,key=window-luma,seconds=1.2,seed=1;..."
std::vector<LightCase> parseCases(const std::string& text) {
    std::vector<LightCase> cases;
    std::istringstream all(text);
    std::string one;
    while (std::getline(all, one, ';')) {
        LightCase c;
        std::istringstream fields(one);
        std::string kv;
        while (std::getline(fields, kv, ',')) {
            const auto eq = kv.find('=');
            if (eq == std::string::npos) continue;
            const std::string k = kv.substr(0, eq);
            const std::string v = kv.substr(eq + 1);
            if (k == "gain") c.gain = std::stod(v);
            if (k == "drift") c.drift = std::stod(v);
            if (k == "wb") c.wb = std::stod(v);
            if (k == "seconds") c.seconds = std::stod(v);
            if (k == "seed") c.seed = std::stoull(v);
            if (k == "ref") c.reference = std::stof(v);
            if (k == "frames") c.frames = std::stoi(v);
            if (k == "key") c.key = v == "chroma" ? KeyMode::Chroma : KeyMode::WindowLuma;
        }
        cases.push_back(c);
    }
    return cases;
}

// The case and a harsher one (same frames: rest, then the first groups' ramps and
// holds, the jaw's among them). With window-luma keying, a +-20 % drift with a +-10 %
// white-balance shift is tracked within a margin of the thesis' key on the steady picture;
// the same on a picture at half the light loses no dot (the thesis' key keys its dots with
// about half their mass there) and is no less precise than the thesis' key on that picture.
TEST(RigLighting, WindowLumaKeyHoldsUnderDriftAndDarkness) {
    FACEBOX_SKIP_UNDER_SANITIZER();
    REQUIRE_RIG();
    LightCase base;
    base.frames = 150;
    const TrackFigures ref = trackClip(base);
    ASSERT_GT(ref.marker_frames, 5000);
    ASSERT_EQ(ref.lost, 0);
    LightCase drift = base;
    drift.drift = 0.2;
    drift.wb = 0.1;
    drift.seed = 2;
    drift.key = KeyMode::WindowLuma;
    const TrackFigures d = trackClip(drift);
    EXPECT_LE(d.lost, ref.lost + 2);
    EXPECT_LE(d.off, ref.off + 10);
    EXPECT_LT(d.rmse, 1.15 * ref.rmse + 0.02);
    EXPECT_GT(d.mean_mass, 0.85 * ref.mean_mass);

    LightCase dark = drift;
    dark.gain = 0.5;
    const TrackFigures w = trackClip(dark);
    dark.key = KeyMode::Chroma;
    const TrackFigures c = trackClip(dark);
    EXPECT_LT(c.mean_mass, 0.7 * ref.mean_mass) << "the thesis' key should lose mass here";
    EXPECT_LE(w.lost, ref.lost + 2);
    EXPECT_LE(w.lost, c.lost);
    EXPECT_LE(w.off, c.off + 10);
    EXPECT_LT(w.rmse, 1.1 * c.rmse + 0.02);
    EXPECT_GT(w.mean_mass, 0.85 * ref.mean_mass);
}

TEST(RigLighting, MeasureCases) {
    REQUIRE_RIG();
    const char* env = std::getenv("FACEBOX_LIGHT_CASES");
    if (env == nullptr) GTEST_SKIP() << "set FACEBOX_LIGHT_CASES to measure";
    for (const LightCase& c : parseCases(env)) trackClip(c);
}

}  // namespace
}  // namespace facebox
