// Eyes in the live pipeline (issue 13 items 1-2): the shipped config's [[eye]] windows, placed
// from their anchor markers, hold the built-in synth's eyes at rest and over the whole session
// (the anchors' expression motion and the camera's shake), and Pipeline::process measures the
// pupil there within half a pixel of the truth while the face moves, from the anchors still
// tracked when one is lost, and not at all when none is.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "firmware-app/config/config.hpp"
#include "hal/synth/session.hpp"
#include "pipeline/pipeline.hpp"
#include "test_frames.hpp"

namespace facebox {
namespace {

using testing::yuyvView;

synth::EyeSide synthSide(EyeSide s) {
    return s == EyeSide::Left ? synth::EyeSide::Left : synth::EyeSide::Right;
}
const char* sideName(EyeSide s) {
    return s == EyeSide::Left ? "left" : "right";
}

Config shippedConfig() {
    return loadConfig(FACEBOX_SOURCE_DIR "/config/facebox.toml");
}

SynthOptions sessionOptions() {
    SynthOptions o;
    o.performance_frames = 240;
    return o;
}

// The window Pipeline::process would place with every anchor at its true centre.
Rect windowFor(const EyeDef& eye, const std::vector<Vec2>& markers) {
    Vec2 mean{};
    for (const int a : eye.anchors) mean = mean + markers[static_cast<std::size_t>(a)];
    mean = (1.0F / static_cast<float>(eye.anchors.size())) * mean;
    return centredWindow(mean + eye.offset, eye.window_w, eye.window_h, 1280, 720);
}

TEST(PipelineEyes, ShippedWindowsHoldTheSynthEyesOverTheSession) {
    const Config config = shippedConfig();
    const Layout& layout = config.layout;
    ASSERT_EQ(layout.eyes.size(), 2U);
    const SynthSession session(layout, sessionOptions());
    std::vector<float> weights(layout.blendshapes.size());
    std::vector<Vec2> markers(layout.markers.size());
    for (const EyeDef& eye : layout.eyes) {
        SCOPED_TRACE(sideName(eye.side));
        const synth::EyeSide side = synthSide(eye.side);
        const synth::EyeGeometry g = synth::eyeGeometry(side);
        // The smallest margin between the eye (its corners, the lash line, the lower lid) and
        // the window's edges, over every frame.
        float margin = 1e9F;
        float at_rest = 0.0F;
        for (int f = 0; f < session.frameCount(); ++f) {
            session.truth(f, weights, markers);
            const Rect w = windowFor(eye, markers);
            const synth::EyeTruth t = session.eyeTruth(f, side);
            // The corners stay where they are (the eyeball turns behind them); the lids move.
            const float m = std::min(
                {g.centre.x - g.half_width - static_cast<float>(w.x0),
                 static_cast<float>(w.x1 - 1) - (g.centre.x + g.half_width),
                 std::min(t.upper_lash, g.centre.y - g.upper_open) - static_cast<float>(w.y0),
                 static_cast<float>(w.y1 - 1) - std::max(t.lower_lid, g.centre.y + g.lower_open)});
            margin = std::min(margin, m);
            if (f == 0) {
                at_rest = m;
                // At rest the window is centred on the eye.
                const float cx = 0.5F * static_cast<float>(w.x0 + w.x1 - 1);
                const float cy = 0.5F * static_cast<float>(w.y0 + w.y1 - 1);
                EXPECT_NEAR(cx, g.centre.x, 1.0F);
                EXPECT_NEAR(cy, g.centre.y, 1.0F);
            }
        }
        std::printf(
            "[ figures ] %s eye window: margin %.1f px at rest, %.1f px at least over %d "
            "frames\n",
            sideName(eye.side), at_rest, margin, session.frameCount());
        EXPECT_GE(margin, 4.0F);
    }
}

struct Errors {
    std::vector<float> pupil;  // px, frames with the eye open and found
    int open = 0;              // frames with the eye open (closure under 0.3)
    int found = 0;             // of them, measured
    [[nodiscard]] float rms() const {
        double s = 0;
        for (const float e : pupil) s += static_cast<double>(e) * e;
        return pupil.empty() ? 0.0F : static_cast<float>(std::sqrt(s / pupil.size()));
    }
    [[nodiscard]] float quantile(double q) {
        if (pupil.empty()) return 0.0F;
        std::sort(pupil.begin(), pupil.end());
        return pupil[std::min(pupil.size() - 1, static_cast<std::size_t>(q * pupil.size()))];
    }
};

// Runs the session's frames [first, last) through a pipeline without a profile; `lose`
// markers are not drawn (moved off the frame). Per eye errors against the synth's truth.
std::vector<Errors> run(const Layout& layout, int first, int last, std::vector<int> lose,
                        std::vector<int>* lost_frames = nullptr) {
    SynthSession session(layout, sessionOptions());
    Pipeline pipeline(layout, PipelineParams{});
    FrameResult result = pipeline.makeResult();
    std::vector<std::uint8_t> frame(1280U * 720U * 2U);
    std::vector<float> weights(layout.blendshapes.size());
    std::vector<Vec2> markers(layout.markers.size());
    std::vector<Errors> errors(layout.eyes.size());
    if (lost_frames != nullptr) lost_frames->assign(lose.size(), 0);
    for (int f = first; f < last; ++f) {
        if (lose.empty()) {
            session.render(f, frame);
        } else {
            session.truth(f, weights, markers);
            for (const int m : lose) markers[static_cast<std::size_t>(m)] = {-500.0F, -500.0F};
            session.renderMarkers(markers, session.eyes(f), f, frame);
        }
        pipeline.process(yuyvView(frame, 1280, 720, static_cast<std::uint64_t>(f)), result);
        for (std::size_t k = 0; k < lose.size() && lost_frames != nullptr; ++k) {
            (*lost_frames)[k] += result.markers[static_cast<std::size_t>(lose[k])].lost ? 1 : 0;
        }
        for (std::size_t e = 0; e < layout.eyes.size(); ++e) {
            const synth::EyeSide side = synthSide(layout.eyes[e].side);
            if (session.eyes(f)[side].blink >= 0.3F) continue;
            Errors& err = errors[e];
            ++err.open;
            const EyeObservation& o = result.eyes[e];
            if (!o.found) continue;
            ++err.found;
            const synth::EyeTruth t = session.eyeTruth(f, side);
            err.pupil.push_back(std::hypot(o.pupil.x - t.pupil.x, o.pupil.y - t.pupil.y));
        }
    }
    return errors;
}

void expectAccurate(const Layout& layout, std::vector<Errors>& errors, const char* what) {
    for (std::size_t e = 0; e < errors.size(); ++e) {
        Errors& err = errors[e];
        SCOPED_TRACE(sideName(layout.eyes[e].side));
        ASSERT_GT(err.open, 20);
        const float found = static_cast<float>(err.found) / static_cast<float>(err.open);
        const float rms = err.rms();
        const float p95 = err.quantile(0.95);
        std::printf(
            "[ figures ] %s, %s eye: found in %.1f %% of %d open frames, pupil error "
            "RMS %.3f px, 95th percentile %.3f px, max %.3f px\n",
            what, sideName(layout.eyes[e].side), 100.0F * found, err.open, rms, p95,
            err.pupil.empty() ? 0.0F : err.pupil.back());
        EXPECT_GE(found, 0.95F);
        EXPECT_LE(rms, 0.25F);
        EXPECT_LE(p95, 0.5F);
    }
}

TEST(PipelineEyes, PupilFollowsTheTruthWhileTheFaceMoves) {
    const Config config = shippedConfig();
    const Layout& layout = config.layout;
    // The calibration segment (rest, every pose held: the anchors' largest motion) and the
    // performance after it.
    const int frames = SynthSession(layout, sessionOptions()).frameCount();
    std::vector<Errors> errors = run(layout, 0, frames, {});
    expectAccurate(layout, errors, "all anchors");
}

TEST(PipelineEyes, LostAnchorsLeaveTheEyeMeasuredFromTheOthers) {
    const Config config = shippedConfig();
    const Layout& layout = config.layout;
    // The nose bridge (an anchor of both eyes) and the left cheekbone: the left eye keeps only
    // its two brow dots, whose own mean sits 55 px above the eye. The window must not follow
    // that mean (it would cut the eye off) but the brows' displacement.
    const std::vector<int> lose = {layout.markerIndex("nose_bridge"),
                                   layout.markerIndex("cheek_l_1")};
    ASSERT_GE(lose[0], 0);
    ASSERT_GE(lose[1], 0);
    const int start = SynthSession::calibrationLength(layout, sessionOptions());
    std::vector<int> lost_frames;
    std::vector<Errors> errors = run(layout, start, start + 120, lose, &lost_frames);
    for (const int n : lost_frames) EXPECT_GE(n, 110);  // the dots are gone: the tracker says so
    expectAccurate(layout, errors, "nose_bridge and cheek_l_1 lost");
}

TEST(PipelineEyes, NoAnchorTrackedMeansTheEyeIsNotMeasured) {
    const Config config = shippedConfig();
    const Layout& layout = config.layout;
    ASSERT_EQ(layout.eyes[0].side, EyeSide::Left);
    SynthSession session(layout, sessionOptions());
    Pipeline pipeline(layout, PipelineParams{});
    FrameResult result = pipeline.makeResult();
    std::vector<std::uint8_t> frame(1280U * 720U * 2U);
    std::vector<float> weights(layout.blendshapes.size());
    std::vector<Vec2> markers(layout.markers.size());
    session.truth(0, weights, markers);
    // Seen first (open, looking ahead), then every anchor of the left eye gone.
    session.renderMarkers(markers, 0, frame);
    pipeline.process(yuyvView(frame, 1280, 720, 0), result);
    ASSERT_TRUE(result.eyes[0].found);
    const Vec2 seen = result.eyes[0].pupil;
    for (const int a : layout.eyes[0].anchors) {
        markers[static_cast<std::size_t>(a)] = {-500.0F, -500.0F};
    }
    for (std::uint64_t f = 1; f < 8; ++f) {
        session.renderMarkers(markers, static_cast<int>(f), frame);
        pipeline.process(yuyvView(frame, 1280, 720, f), result);
    }
    for (const int a : layout.eyes[0].anchors) {
        ASSERT_TRUE(result.markers[static_cast<std::size_t>(a)].lost) << layout.markers[a].name;
    }
    EXPECT_FALSE(result.eyes[0].found);
    EXPECT_EQ(result.eyes[0].confidence, 0.0F);
    EXPECT_EQ(result.eyes[0].pupil.x, seen.x);  // held, not jumping
    EXPECT_EQ(result.eyes[0].pupil.y, seen.y);
    // The right eye keeps its own anchors (all but the shared nose bridge).
    EXPECT_TRUE(result.eyes[1].found);
    EXPECT_GT(result.eyes[1].confidence, 0.5F);
    // After a reset nothing is held.
    pipeline.reset();
    pipeline.process(yuyvView(frame, 1280, 720, 9), result);
    EXPECT_FALSE(result.eyes[0].found);
    EXPECT_EQ(result.eyes[0].pupil.x, 0.0F);
}

TEST(PipelineEyes, ALayoutWithoutEyesMeasuresNone) {
    Config config = shippedConfig();
    config.layout.eyes.clear();
    Pipeline pipeline(config.layout, PipelineParams{});
    FrameResult result = pipeline.makeResult();
    EXPECT_TRUE(result.eyes.empty());
    std::vector<std::uint8_t> frame(1280U * 720U * 2U, 128);
    pipeline.process(yuyvView(frame, 1280, 720, 0), result);
    EXPECT_TRUE(result.eyes.empty());
}

}  // namespace
}  // namespace facebox
