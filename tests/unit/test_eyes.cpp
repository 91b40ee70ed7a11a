// Eyes: the built-in synth's eyes (hal/synth/eyes.hpp: geometry, behaviour, channels, the
// renderer's eye boxes) and the measurement (pipeline/eyes.hpp) on rendered frames with their
// ground truth: pupil error over the gaze range, aperture against closure, closed eyes held,
// the highlight and a covering lid, and blinks found from the aperture over a long session.
// (The measurement's kernels alone, against their scalar reference: test_eye_measure.cpp.)
// The figures are printed ([ figures ] lines) for docs and reports.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>
#include <vector>

#include "hal/synth/eyes.hpp"
#include "hal/synth/session.hpp"
#include "pipeline/eyes.hpp"
#include "../support/sanitizers.hpp"

namespace facebox {
namespace {

using synth::EyePair;
using synth::EyeSide;
using synth::EyeState;

constexpr float kDeg = 3.14159265F / 180.0F;
constexpr EyeSide kSides[2] = {EyeSide::Left, EyeSide::Right};
const char* sideName(EyeSide s) {
    return s == EyeSide::Left ? "left" : "right";
}

// Two markers far from the eyes (the dots are not what is tested here).
Layout tinyLayout(int width, int height) {
    const float sx = static_cast<float>(width) / 1280.0F;
    const float sy = static_cast<float>(height) / 720.0F;
    Layout l;
    l.regions = {"face"};
    l.markers = {{"a", MarkerColor::Blue, {600.0F * sx, 560.0F * sy}, 24, 24, 0},
                 {"b", MarkerColor::Green, {700.0F * sx, 560.0F * sy}, 24, 24, 0}};
    l.groups = {{"wiggle", 0}};
    l.blendshapes = {{"jawOpen", 0, {1.0F, 0.0F}}, {"jawLeft", 0, {0.0F, 1.0F}}};
    return l;
}

SynthOptions eyeOptions(int performance_frames = 0, int width = 1280, int height = 720) {
    SynthOptions o;
    o.width = width;
    o.height = height;
    o.performance_frames = performance_frames;
    o.rest_frames = 1;
    o.ramp_frames = 0;
    o.hold_frames = 1;
    return o;
}

struct Rig {
    Layout layout;
    SynthSession session;
    std::vector<std::uint8_t> frame;
    std::vector<Vec2> markers;
    explicit Rig(const SynthOptions& o)
        : layout(tinyLayout(o.width, o.height)),
          session(layout, o),
          frame(static_cast<std::size_t>(o.width) * o.height * 2),
          markers{layout.markers[0].at, layout.markers[1].at} {}

    FrameView view() const {
        FrameView f;
        f.format = PixelFormat::Yuyv;
        f.width = session.options().width;
        f.height = session.options().height;
        f.plane[0] = frame.data();
        f.stride[0] = f.width * 2;
        return f;
    }
    FrameView render(const EyePair& eyes, int noise = 0) {
        session.renderMarkers(markers, eyes, noise, frame);
        return view();
    }
    FrameView renderFrame(int i) {
        session.render(i, frame);
        return view();
    }
    // The eye window a layout would give: about 1.4 eye widths by 2 eye heights, centred on the
    // open eye looking ahead.
    [[nodiscard]] Rect window(EyeSide side) const {
        const Vec2 c = session.eyeTruthOf(side, EyeState{}).pupil;
        const int w = static_cast<int>(std::lround(0.094 * session.options().width));
        const int h = static_cast<int>(std::lround(0.089 * session.options().height));
        return centredWindow(c, w, h, session.options().width, session.options().height);
    }
};

EyePair both(const EyeState& s) {
    EyePair p;
    p.eye = {s, s};
    return p;
}

float dist(Vec2 a, Vec2 b) {
    return std::hypot(a.x - b.x, a.y - b.y);
}

// FACEBOX_EYE_DUMP=DIR writes the eye windows as PGM (luma) for a look.
void dump(const FrameView& f, Rect r, const std::string& name) {
    const char* dir = std::getenv("FACEBOX_EYE_DUMP");
    if (dir == nullptr) return;
    std::ofstream out(std::string(dir) + "/" + name + ".pgm", std::ios::binary);
    out << "P5\n" << r.width() << " " << r.height() << "\n255\n";
    for (int y = r.y0; y < r.y1; ++y) {
        for (int x = r.x0; x < r.x1; ++x)
            out.put(static_cast<char>(f.plane[0][y * f.stride[0] + 2 * x]));
    }
}

// ---- the synth's eyes ----

TEST(EyeSynth, ChannelsFollowArkitSides) {
    EyePair p;
    p[EyeSide::Left].yaw = -0.3F;  // the left eye (picture right) toward the picture's -x: the nose
    p[EyeSide::Right].yaw = -0.3F;  // the right eye (picture left) toward -x: outward
    p[EyeSide::Left].pitch = 0.2F;
    p[EyeSide::Right].blink = 0.7F;
    const auto ch = synth::eyeChannels(p);
    const auto at = [&](const char* name) {
        for (int i = 0; i < synth::kEyeChannelCount; ++i) {
            if (std::string(synth::kEyeChannelNames[i]) == name) return ch[i];
        }
        ADD_FAILURE() << name;
        return -1.0F;
    };
    EXPECT_NEAR(at("eyeLookInLeft"), 0.3F / synth::kLookFullScale, 1e-5);
    EXPECT_EQ(at("eyeLookOutLeft"), 0.0F);
    EXPECT_NEAR(at("eyeLookOutRight"), 0.3F / synth::kLookFullScale, 1e-5);
    EXPECT_EQ(at("eyeLookInRight"), 0.0F);
    EXPECT_NEAR(at("eyeLookUpLeft"), 0.2F / synth::kLookFullScale, 1e-5);
    EXPECT_EQ(at("eyeLookDownLeft"), 0.0F);
    EXPECT_NEAR(at("eyeBlinkRight"), 0.7F, 1e-6);
    EXPECT_EQ(at("eyeBlinkLeft"), 0.0F);
    p[EyeSide::Left].yaw = 2.0F;  // beyond full scale: clamped
    EXPECT_EQ(synth::eyeChannels(p)[3], 1.0F);

    // The actor's left eye is on the picture's right; yaw > 0 moves a pupil to the picture's +x,
    // pitch > 0 up.
    Rig rig(eyeOptions());
    const Vec2 left = rig.session.eyeTruthOf(EyeSide::Left, {}).pupil;
    const Vec2 right = rig.session.eyeTruthOf(EyeSide::Right, {}).pupil;
    EXPECT_GT(left.x, 640.0F);
    EXPECT_LT(right.x, 640.0F);
    EyeState s;
    s.yaw = 0.3F;
    s.pitch = 0.2F;
    const Vec2 moved = rig.session.eyeTruthOf(EyeSide::Left, s).pupil;
    EXPECT_GT(moved.x, left.x + 5.0F);
    EXPECT_LT(moved.y, left.y - 3.0F);
}

TEST(EyeSynth, OnlyTheEyeBoxesChangeWithTheEyes) {
    Rig rig(eyeOptions());
    std::vector<std::uint8_t> open(rig.frame.size());
    rig.render(EyePair{}, 3);
    open = rig.frame;
    EyeState closed;
    closed.blink = 1.0F;
    closed.yaw = 0.3F;
    rig.render(both(closed), 3);
    const Rect boxes[2] = {rig.session.eyeBox(EyeSide::Left), rig.session.eyeBox(EyeSide::Right)};
    long changed_inside = 0;
    long changed_outside = 0;
    const int w = rig.session.options().width;
    for (std::size_t i = 0; i < open.size(); ++i) {
        if (open[i] == rig.frame[i]) continue;
        const int x = static_cast<int>(i / 2) % w;
        const int y = static_cast<int>(i / 2) / w;
        bool inside = false;
        for (const Rect& b : boxes)
            inside = inside || (x >= b.x0 && x < b.x1 && y >= b.y0 && y < b.y1);
        (inside ? changed_inside : changed_outside) += 1;
    }
    EXPECT_GT(changed_inside, 2000);
    EXPECT_EQ(changed_outside, 0);
    // The boxes stay clear of the default layout's dots (brows above, nose bridge beside).
    EXPECT_GT(boxes[0].y0, 212 + 20);
    EXPECT_LT(boxes[1].x1, 640 - 10);
    EXPECT_GT(boxes[0].x0, 640 + 10);
    // Eyes open looking ahead are the background: the timeline-less render is the same.
    rig.session.renderMarkers(rig.markers, 3, rig.frame);
    EXPECT_EQ(rig.frame, open);
}

// What a frame with moving eyes costs to render is measured by the benchmark
// SynthRender/eyes_moving/1280x720 (bench/bench_eyes.cpp), not asserted here.

TEST(EyeSynth, BehaviourIsNaturalAndDeterministic) {
    constexpr double kFps = 30.0;
    constexpr int kFrames = 30 * 600;  // ten minutes
    const synth::EyeTimeline t = synth::generateEyeMotion(kFrames, kFps, 5);
    const synth::EyeTimeline same = synth::generateEyeMotion(kFrames, kFps, 5);
    const synth::EyeTimeline other = synth::generateEyeMotion(kFrames, kFps, 6);
    ASSERT_EQ(t.frames.size(), static_cast<std::size_t>(kFrames));
    EXPECT_EQ(t.frames[1234].eye[0].yaw, same.frames[1234].eye[0].yaw);
    EXPECT_EQ(t.blinks.size(), same.blinks.size());
    EXPECT_NE(t.frames[1234].eye[0].yaw, other.frames[1234].eye[0].yaw);

    const double minutes = kFrames / kFps / 60.0;
    const double rate = static_cast<double>(t.blinks.size()) / minutes;
    int partial = 0;
    double shortest = 1e9;
    double longest = 0.0;
    for (const synth::BlinkEvent& b : t.blinks) {
        partial += b.peak < 0.9F ? 1 : 0;
        // Frames with closure > 0 span the blink's duration to within a frame each side.
        const double d = (b.last - b.first + 1) / kFps;
        shortest = std::min(shortest, d);
        longest = std::max(longest, d);
    }
    // Saccades: peak angular speed between frames; fixations: frames that hardly move.
    double peak_speed = 0.0;
    int still = 0;
    int fast = 0;
    float min_pitch = 0.0F;
    float max_yaw = 0.0F;
    for (int f = 1; f < kFrames; ++f) {
        const EyeState& a = t.frames[f - 1].eye[0];
        const EyeState& b = t.frames[f].eye[0];
        const double speed = std::hypot(b.yaw - a.yaw, b.pitch - a.pitch) / kDeg * kFps;
        peak_speed = std::max(peak_speed, speed);
        still += speed < 2.0 ? 1 : 0;
        fast += speed > 100.0 ? 1 : 0;
        min_pitch = std::min(min_pitch, b.pitch);
        max_yaw = std::max(max_yaw, std::abs(b.yaw));
    }
    std::printf(
        "[ figures ] synth eyes, 10 min: %.1f blinks/min, %d of %zu partial, %.0f-%.0f ms, "
        "peak saccade %.0f deg/s, %.0f %% of frames fixating, %.0f %% in saccades\n",
        rate, partial, t.blinks.size(), shortest * 1000.0, longest * 1000.0, peak_speed,
        100.0 * still / kFrames, 100.0 * fast / kFrames);
    EXPECT_GE(rate, 15.0);
    EXPECT_LE(rate, 20.0);
    EXPECT_GE(partial, static_cast<int>(t.blinks.size() / 8));
    EXPECT_LE(partial, static_cast<int>(t.blinks.size() / 2));
    EXPECT_GE(shortest, 0.066);
    EXPECT_LE(longest, 0.3 + 2.0 / kFps);
    EXPECT_GT(peak_speed, 300.0);
    EXPECT_GT(still, kFrames / 3);
    EXPECT_GT(fast, kFrames / 100);
    EXPECT_LT(min_pitch, -15.0F * kDeg);
    EXPECT_GT(max_yaw, 20.0F * kDeg);
    EXPECT_LE(max_yaw, 25.0F * kDeg + 1e-4F);
}

// ---- the measurement ----

TEST(Eyes, PupilErrorIsSmallAcrossTheGazeRange) {
    Rig rig(eyeOptions());
    double sum2 = 0.0;
    double worst = 0.0;
    int n = 0;
    int noise = 0;
    for (const EyeSide side : kSides) {
        for (int pitch = -20; pitch <= 15; pitch += 5) {
            for (int yaw = -25; yaw <= 25; yaw += 5) {
                EyeState s;
                s.yaw = static_cast<float>(yaw) * kDeg;
                s.pitch = static_cast<float>(pitch) * kDeg;
                const FrameView f = rig.render(both(s), ++noise);
                EyeMeasurer m;
                const EyeObservation o = m.measure(f, rig.window(side));
                const Vec2 truth = rig.session.eyeTruthOf(side, s).pupil;
                EXPECT_TRUE(o.found) << sideName(side) << " yaw " << yaw << " pitch " << pitch;
                EXPECT_GT(o.confidence, 0.8F)
                    << sideName(side) << " yaw " << yaw << " pitch " << pitch;
                const double e = dist(o.pupil, truth);
                EXPECT_LT(e, 1.0) << sideName(side) << " yaw " << yaw << " pitch " << pitch
                                  << ": measured " << o.pupil.x << "," << o.pupil.y << " truth "
                                  << truth.x << "," << truth.y;
                if (yaw == 25 && pitch == 15)
                    dump(f, rig.window(side), std::string("gaze_") + sideName(side));
                sum2 += e * e;
                worst = std::max(worst, e);
                ++n;
            }
        }
    }
    const double rms = std::sqrt(sum2 / n);
    std::printf(
        "[ figures ] pupil error over yaw +-25, pitch -20..15 deg (%d eyes, 1280x720, noise 3): "
        "RMS %.3f px, worst %.3f px\n",
        n, rms, worst);
    EXPECT_LT(rms, 0.4);
}

TEST(Eyes, ApertureFallsWithClosureAndAClosedEyeHoldsThePupil) {
    Rig rig(eyeOptions());
    for (const EyeSide side : kSides) {
        EyeMeasurer m;
        EyeState s;
        s.yaw = 0.15F;
        s.pitch = -0.05F;
        const EyeObservation open = m.measure(rig.render(both(s)), rig.window(side));
        ASSERT_TRUE(open.found);
        const synth::EyeTruth t0 = rig.session.eyeTruthOf(side, s);
        // The measured upper lid is the top of its lashes.
        std::printf(
            "[ figures ] %s eye open: aperture %.2f px (truth %.2f from the lashes' top), "
            "lids %.2f / %.2f (truth %.2f / %.2f)\n",
            sideName(side), open.aperture, t0.lower_lid - t0.upper_lash, open.upper_lid,
            open.lower_lid, t0.upper_lash, t0.lower_lid);
        EXPECT_NEAR(open.upper_lid, t0.upper_lash, 1.0F);
        EXPECT_NEAR(open.lower_lid, t0.lower_lid, 1.0F);
        float previous = open.aperture;
        float lid_error = 0.0F;
        for (int k = 1; k <= 20; ++k) {
            s.blink = static_cast<float>(k) / 20.0F;
            const EyeObservation o = m.measure(rig.render(both(s), k), rig.window(side));
            EXPECT_LE(o.aperture, previous + 0.6F)
                << sideName(side) << " closure " << s.blink << " found " << o.found << " conf "
                << o.confidence << " pupil " << o.pupil.x << "," << o.pupil.y << " lids "
                << o.upper_lid << " " << o.lower_lid;
            previous = std::min(previous, o.aperture);
            const synth::EyeTruth t = rig.session.eyeTruthOf(side, s);
            if (s.blink <= 0.5F)
                lid_error =
                    std::max(lid_error, std::abs(o.aperture - (t.lower_lid - t.upper_lash)));
            if (k == 20) {
                dump(rig.view(), rig.window(side), std::string("closed_") + sideName(side));
                EXPECT_FALSE(o.found);
                EXPECT_LT(o.confidence, EyeMeasurer::kHoldConfidence);
                EXPECT_LT(o.aperture, 0.2F * open.aperture);
            }
            if (!o.found) {
                // Held: the last pupil measured with the eye open enough.
                EXPECT_LT(dist(o.pupil, open.pupil), 1.5F) << "closure " << s.blink;
            }
        }
        std::printf("[ figures ] %s eye: aperture within %.2f px of the truth up to closure 0.5\n",
                    sideName(side), lid_error);
        // Opening again: found at once, at the pupil.
        s.blink = 0.0F;
        const EyeObservation again = m.measure(rig.render(both(s), 40), rig.window(side));
        EXPECT_TRUE(again.found);
        EXPECT_LT(dist(again.pupil, t0.pupil), 1.0F);
    }
}

TEST(Eyes, TheHighlightDoesNotBiasThePupil) {
    SynthOptions plain = eyeOptions();
    plain.eye_highlight = false;
    plain.noise_sigma = 0.0;
    SynthOptions shiny = plain;
    shiny.eye_highlight = true;
    Rig a(plain);
    Rig b(shiny);
    double sum = 0.0;
    double worst = 0.0;
    int n = 0;
    for (int yaw = -25; yaw <= 25; yaw += 5) {
        for (int pitch = -15; pitch <= 15; pitch += 10) {
            EyeState s;
            s.yaw = static_cast<float>(yaw) * kDeg;
            s.pitch = static_cast<float>(pitch) * kDeg;
            for (const EyeSide side : kSides) {
                EyeMeasurer ma;
                EyeMeasurer mb;
                const EyeObservation oa = ma.measure(a.render(both(s)), a.window(side));
                const EyeObservation ob = mb.measure(b.render(both(s)), b.window(side));
                ASSERT_TRUE(oa.found && ob.found);
                if (yaw == 0 && pitch == -15)
                    dump(b.view(), b.window(side), std::string("shiny_") + sideName(side));
                const double d = dist(oa.pupil, ob.pupil);
                sum += d;
                worst = std::max(worst, d);
                ++n;
            }
        }
    }
    std::printf(
        "[ figures ] highlight on vs off (no noise): pupil moves %.3f px on average, %.3f at "
        "worst\n",
        sum / n, worst);
    EXPECT_LT(sum / n, 0.15);
    EXPECT_LT(worst, 0.5);
}

TEST(Eyes, ALidCoveringPartOfTheIrisDoesNotPullThePupil) {
    Rig rig(eyeOptions());
    double worst = 0.0;
    double worst_centroid_like = 0.0;
    for (const EyeSide side : kSides) {
        EyeMeasurer m;
        for (int k = 0; k <= 12; ++k) {
            EyeState s;
            s.yaw = (side == EyeSide::Left ? 0.2F : -0.1F);
            s.blink = 0.2F + 0.03F * static_cast<float>(k);
            const synth::EyeTruth t = rig.session.eyeTruthOf(side, s);
            const float r = 11.5F;
            const float cover = (t.upper_lid - (t.pupil.y - r)) / (2.0F * r);
            if (cover < 0.05F || cover > 0.45F) continue;
            const EyeObservation o = m.measure(rig.render(both(s), k), rig.window(side));
            if (k == 8)
                dump(rig.view(), rig.window(side), std::string("covered_") + sideName(side));
            EXPECT_TRUE(o.found) << "cover " << cover;
            const double e = dist(o.pupil, t.pupil);
            EXPECT_LT(e, 1.0) << sideName(side) << " cover " << cover << ": " << o.pupil.x << ","
                              << o.pupil.y << " truth " << t.pupil.x << "," << t.pupil.y;
            worst = std::max(worst, e);
            // What the visible part's centroid would say: half the covered height lower.
            worst_centroid_like = std::max(worst_centroid_like, static_cast<double>(cover * r));
        }
    }
    std::printf(
        "[ figures ] iris covered 5-45 %% by the upper lid: pupil error at worst %.3f px "
        "(a centroid of the visible part would be ~%.1f px off)\n",
        worst, worst_centroid_like);
}

TEST(Eyes, LookingDownOrSquintingIsNotABlink) {
    Rig rig(eyeOptions());
    for (const EyeSide side : kSides) {
        EyeMeasurer m;
        const float rest = m.measure(rig.render(EyePair{}), rig.window(side)).aperture;
        EyeState down;
        down.pitch = -22.0F * kDeg;
        const float looking_down = m.measure(rig.render(both(down), 1), rig.window(side)).aperture;
        down.squint = 0.6F;
        const EyeObservation both_ = m.measure(rig.render(both(down), 2), rig.window(side));
        std::printf(
            "[ figures ] %s eye aperture: rest %.2f px, looking down 22 deg %.2f (%.0f %%), "
            "and squinting 0.6 %.2f (%.0f %%)\n",
            sideName(side), rest, looking_down, 100.0 * looking_down / rest, both_.aperture,
            100.0 * both_.aperture / rest);
        EXPECT_GT(looking_down, 0.7F * rest);
        EXPECT_GT(both_.aperture, 0.55F * rest);
        EXPECT_TRUE(both_.found);
    }
}

// Blinks from the aperture alone, over a long session of the synth's natural behaviour
// (saccades, pursuit, looking down, squints and wides included): a blink is a run of frames
// whose closure read linearly from the aperture (closed eye 1, the session's median 0) is 0.45
// or more; a blink of the truth is one whose closure reached 0.5 at a frame.
TEST(Eyes, BlinksAreFoundFromTheAperture) {
    FACEBOX_SKIP_UNDER_SANITIZER();
    constexpr int kFrames = 30 * 330;  // 5.5 minutes: ~100 blinks
    Rig rig(eyeOptions(kFrames));
    const int first = rig.session.schedule().performance_start;
    const int n = rig.session.frameCount();
    for (const EyeSide side : kSides) {
        EyeMeasurer m;
        std::vector<float> aperture(static_cast<std::size_t>(n));
        double pupil2 = 0.0;
        int pupil_n = 0;
        int open_frames = 0;
        // Gaze from the pupil with the eye's geometry known (what calibration will estimate from
        // its look-left/right/up/down steps): the angle error the measurement alone leaves.
        const Vec2 rest = rig.session.eyeTruthOf(side, {}).pupil;
        const float depth = std::sqrt(31.0F * 31.0F - 11.5F * 11.5F);  // px at 1280x720
        double yaw2 = 0.0;
        double pitch2 = 0.0;
        double look2 = 0.0;
        for (int f = first; f < n; ++f) {
            const EyeObservation o = m.measure(rig.renderFrame(f), rig.window(side));
            aperture[f] = o.aperture;
            const EyeState& s = rig.session.eyes(f)[side];
            open_frames += s.blink == 0.0F ? 1 : 0;
            if (o.found && s.blink == 0.0F) {
                const double e = dist(o.pupil, rig.session.eyeTruth(f, side).pupil);
                pupil2 += e * e;
                ++pupil_n;
                const double pitch =
                    std::asin(std::clamp((rest.y - o.pupil.y) / depth, -1.0F, 1.0F));
                const double yaw = std::asin(
                    std::clamp((o.pupil.x - rest.x) / (depth * static_cast<float>(std::cos(pitch))),
                               -1.0F, 1.0F));
                yaw2 += (yaw - s.yaw) * (yaw - s.yaw);
                pitch2 += (pitch - s.pitch) * (pitch - s.pitch);
                // The four eyeLook* channels of this side, from the estimate and the truth.
                EyePair est = rig.session.eyes(f);
                est[side].yaw = static_cast<float>(yaw);
                est[side].pitch = static_cast<float>(pitch);
                const auto a = synth::eyeChannels(est);
                const auto b = synth::eyeChannels(rig.session.eyes(f));
                const int o0 = side == EyeSide::Left ? 0 : 7;
                for (int k = 1; k <= 4; ++k)
                    look2 += (a[o0 + k] - b[o0 + k]) * (a[o0 + k] - b[o0 + k]);
            }
        }
        std::vector<float> sorted(aperture.begin() + first, aperture.end());
        std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
        const float median = sorted[sorted.size() / 2];
        // What calibration will do (its "eyes closed" step): the aperture of a closed eye, so
        // a closure can be read from the aperture linearly between closed and open (median).
        EyeMeasurer closed_measurer;
        EyeState shut;
        shut.blink = 1.0F;
        const float closed =
            closed_measurer.measure(rig.render(both(shut)), rig.window(side)).aperture;
        std::vector<char> low(static_cast<std::size_t>(n), 0);
        double blink2 = 0.0;
        for (int f = first; f < n; ++f) {
            const float b =
                std::clamp(1.0F - (aperture[f] - closed) / (median - closed), 0.0F, 1.0F);
            low[f] = b >= 0.45F ? 1 : 0;
            const double e = b - rig.session.eyes(f)[side].blink;
            blink2 += e * e;
        }
        const double blink_rmse = std::sqrt(blink2 / (n - first));
        // Truth: blinks whose closure reached 0.5 at a frame (a shorter partial one may or may
        // not be seen); any frame of a blink (closure > 0) may carry the detection.
        std::vector<char> blinking(static_cast<std::size_t>(n), 0);
        int truth = 0;
        int detected = 0;
        for (const synth::BlinkEvent& b : rig.session.blinks()) {
            if (b.first < first) continue;
            bool seen = false;
            for (int f = b.first; f <= b.last; ++f) {
                blinking[f] = 1;
                seen = seen || low[f] != 0;
            }
            if (b.peak >= 0.5F) {
                ++truth;
                detected += seen ? 1 : 0;
            }
        }
        // False blinks: runs of low frames touching no blink; and where they happened.
        int false_blinks = 0;
        int false_saccade = 0;
        int false_down = 0;
        int looking_down = 0;
        int saccade_frames = 0;
        for (int f = first; f < n; ++f) {
            const EyeState& s = rig.session.eyes(f)[side];
            const EyeState& p = rig.session.eyes(std::max(first, f - 1))[side];
            const bool saccade = std::hypot(s.yaw - p.yaw, s.pitch - p.pitch) / kDeg * 30.0 > 100.0;
            const bool down = s.pitch < -12.0F * kDeg;
            looking_down += down ? 1 : 0;
            saccade_frames += saccade ? 1 : 0;
            if (low[f] == 0 || blinking[f] != 0) continue;
            if (f == first || low[f - 1] == 0 || blinking[f - 1] != 0) {
                ++false_blinks;
                false_saccade += saccade ? 1 : 0;
                false_down += down ? 1 : 0;
            }
        }
        const double pct = 100.0 * detected / std::max(1, truth);
        std::printf(
            "[ figures ] %s eye, %d frames: %d of %d blinks found (%.1f %%), %d false "
            "(%d on saccades of %d frames, %d looking down of %d frames); pupil RMS %.3f px "
            "over the %d of %d open frames where found; aperture open (median) %.2f px, closed "
            "%.2f px; a "
            "linear eyeBlink from them: RMSE %.3f\n",
            sideName(side), n - first, detected, truth, pct, false_blinks, false_saccade,
            saccade_frames, false_down, looking_down, std::sqrt(pupil2 / std::max(1, pupil_n)),
            pupil_n, open_frames, median, closed, blink_rmse);
        const double yaw_rms = std::sqrt(yaw2 / std::max(1, pupil_n)) / kDeg;
        const double pitch_rms = std::sqrt(pitch2 / std::max(1, pupil_n)) / kDeg;
        std::printf(
            "[ figures ] %s eye: gaze from the pupil with the geometry known: RMS %.3f deg "
            "yaw, %.3f deg pitch; eyeLook* RMSE %.4f\n",
            sideName(side), yaw_rms, pitch_rms, std::sqrt(look2 / (4.0 * std::max(1, pupil_n))));
        EXPECT_LT(yaw_rms, 0.5);
        EXPECT_LT(pitch_rms, 0.5);
        EXPECT_GE(truth, 80);
        EXPECT_GE(pupil_n, open_frames - open_frames / 200) << "found in most open frames";
        EXPECT_GE(pct, 98.0);
        EXPECT_EQ(false_blinks, 0);
        EXPECT_GT(looking_down, 100);
        EXPECT_GT(saccade_frames, 100);
    }
}

// A wrong idea of the iris's size (a window much larger or smaller than usual) is corrected
// from the first frames.
TEST(Eyes, LearnsTheIrisRadius) {
    Rig rig(eyeOptions());
    for (const Rect window : {rig.window(EyeSide::Left), Rect{690, 250, 810, 340}}) {
        EyeMeasurer fresh;
        EyeState s;
        s.yaw = 0.1F;
        const EyeObservation o = fresh.measure(rig.render(both(s), 1), window);
        const Vec2 truth = rig.session.eyeTruthOf(EyeSide::Left, s).pupil;
        EXPECT_TRUE(o.found);
        EXPECT_LT(dist(o.pupil, truth), 0.5F);
        EXPECT_NEAR(fresh.expectedIrisRadius(), 11.5F, 1.5F) << window.width();
    }
    // A window twice as wide and tall (a first guess of 24 px), one of 80 x 48 (8 px): the
    // radius is learnt over a few frames of an open eye and the pupil is right throughout.
    const Vec2 c = rig.session.eyeTruthOf(EyeSide::Left, {}).pupil;
    for (const Rect window :
         {centredWindow(c, 240, 128, 1280, 720), centredWindow(c, 80, 48, 1280, 720)}) {
        EyeMeasurer m;
        float worst = 0.0F;
        for (int f = 0; f < 30; ++f) {
            EyeState s;
            s.yaw = 0.01F * static_cast<float>(f % 10) - 0.05F;
            const EyeObservation o = m.measure(rig.render(both(s), f), window);
            EXPECT_TRUE(o.found) << window.width() << " frame " << f;
            worst = std::max(worst, dist(o.pupil, rig.session.eyeTruthOf(EyeSide::Left, s).pupil));
        }
        std::printf(
            "[ figures ] %dx%d window: iris radius learnt %.2f px, pupil error at worst "
            "%.3f px over 30 frames\n",
            window.width(), window.height(), m.expectedIrisRadius(), worst);
        EXPECT_LT(worst, 0.5F);
        EXPECT_NEAR(m.expectedIrisRadius(), 11.5F, 1.5F);
    }
}

// Twice the sensor noise (sigma 6 per byte): the pupil and the blink's aperture still hold.
TEST(Eyes, TwiceTheNoise) {
    SynthOptions o = eyeOptions();
    o.noise_sigma = 6.0;
    Rig rig(o);
    double sum2 = 0.0;
    int n = 0;
    for (const EyeSide side : kSides) {
        EyeMeasurer m;
        for (int yaw = -20; yaw <= 20; yaw += 10) {
            for (int pitch = -15; pitch <= 15; pitch += 15) {
                EyeState s;
                s.yaw = static_cast<float>(yaw) * kDeg;
                s.pitch = static_cast<float>(pitch) * kDeg;
                const EyeObservation obs = m.measure(rig.render(both(s), ++n), rig.window(side));
                EXPECT_TRUE(obs.found);
                const double e = dist(obs.pupil, rig.session.eyeTruthOf(side, s).pupil);
                sum2 += e * e;
            }
        }
        EyeState half;
        half.blink = 0.5F;
        const float open = m.measure(rig.render(EyePair{}, 90), rig.window(side)).aperture;
        const float closing = m.measure(rig.render(both(half), 91), rig.window(side)).aperture;
        EXPECT_LT(closing, 0.6F * open);
    }
    const double rms = std::sqrt(sum2 / n);
    std::printf("[ figures ] noise sigma 6: pupil RMS %.3f px over %d eyes\n", rms, n);
    EXPECT_LT(rms, 0.3);
}

// A smaller frame: the same measurement at 640x360 (eyes half as large).
TEST(Eyes, WorksAtHalfResolution) {
    Rig rig(eyeOptions(0, 640, 360));
    double worst = 0.0;
    for (const EyeSide side : kSides) {
        for (int yaw = -20; yaw <= 20; yaw += 10) {
            EyeState s;
            s.yaw = static_cast<float>(yaw) * kDeg;
            s.pitch = -0.1F;
            EyeMeasurer m;
            const EyeObservation o = m.measure(rig.render(both(s), yaw + 30), rig.window(side));
            EXPECT_TRUE(o.found);
            worst = std::max(
                worst, static_cast<double>(dist(o.pupil, rig.session.eyeTruthOf(side, s).pupil)));
        }
    }
    std::printf("[ figures ] 640x360: pupil error at worst %.3f px\n", worst);
    EXPECT_LT(worst, 0.8);
}

}  // namespace
}  // namespace facebox
