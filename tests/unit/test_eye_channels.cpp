// Eye calibration and the eye channels end to end (issue 13 items 3, 4 and 6): the built-in
// synth with the shipped config is calibrated offline like any recording (rest, groups, the
// seven eye steps from its schedule), then its performance is run through the pipeline and
// the 14 ARKit eye channels and the eyes' angles are held against the synth's truth.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "firmware-app/cli/offline.hpp"
#include "firmware-app/config/config.hpp"
#include "hal/synth/session.hpp"
#include "pipeline/eye_solver.hpp"
#include "pipeline/pipeline.hpp"
#include "../support/sanitizers.hpp"
#include "test_frames.hpp"

namespace facebox {
namespace {

using testing::yuyvView;

constexpr double kDeg = 57.29577951308232;

// Renders a session once and hands its frames out as a FrameSource (calibrateFromSource's
// input), and by index for the replay.
class SessionFrames final : public FrameSource {
  public:
    explicit SessionFrames(SynthSession& s) : session_(s) {
        info_.width = s.options().width;
        info_.height = s.options().height;
        info_.fps = s.options().fps;
        info_.description = "synth";
        const std::size_t bytes = static_cast<std::size_t>(info_.width) * info_.height * 2;
        frames_.resize(static_cast<std::size_t>(s.frameCount()));
        for (int i = 0; i < s.frameCount(); ++i) {
            frames_[static_cast<std::size_t>(i)].resize(bytes);
            s.render(i, frames_[static_cast<std::size_t>(i)]);
        }
    }
    ReadStatus read(FrameView& out) override {
        if (next_ >= static_cast<int>(frames_.size())) return ReadStatus::End;
        out = view(next_);
        ++next_;
        return ReadStatus::Ok;
    }
    [[nodiscard]] const SourceInfo& info() const override { return info_; }
    [[nodiscard]] FrameView view(int i) const {
        FrameView v = yuyvView(frames_[static_cast<std::size_t>(i)], info_.width, info_.height);
        v.sequence = static_cast<std::uint64_t>(i);
        v.timestamp_ns = static_cast<std::int64_t>(i * 1e9 / info_.fps);
        return v;
    }

  private:
    SynthSession& session_;
    SourceInfo info_;
    std::vector<std::vector<std::uint8_t>> frames_;
    int next_ = 0;
};

struct Figures {
    int blinks = 0, found = 0, false_blinks = 0;
    double blink_rmse = 0, yaw_rms = 0, pitch_rms = 0, look_rmse = 0, squint_rmse = 0,
           wide_rmse = 0;
    int gaze_frames = 0;
};

synth::EyeSide synthSide(EyeSide s) {
    return s == EyeSide::Left ? synth::EyeSide::Left : synth::EyeSide::Right;
}

// Calibrates `session` offline and replays its performance; the figures over both eyes.
Figures run(const Config& config, SynthSession& session, Profile* profile_out = nullptr) {
    const Layout& layout = config.layout;
    SessionFrames frames(session);
    const SynthSchedule& sc = session.schedule();
    Profile profile =
        calibrateFromSource(config, frames, sc.rest, sc.groups, sc.eye_steps, nullptr);
    if (profile_out != nullptr) *profile_out = profile;
    Pipeline pipeline(layout, config.pipeline);
    pipeline.setProfile(std::make_shared<const Profile>(profile), true);
    FrameResult r = pipeline.makeResult();
    const int first = sc.performance_start;
    const int n = session.frameCount() - first;
    // [frame][eye]: measured blink, and the truth.
    std::vector<std::vector<float>> blink(layout.eyes.size(), std::vector<float>(n));
    Figures f;
    double sb = 0, sy = 0, sp = 0, sl = 0, ss = 0, sw = 0;
    int nb = 0, nl = 0;
    for (int i = 0; i < n; ++i) {
        // The pipeline starts tracking at the performance (its windows start at the rest pose).
        pipeline.process(frames.view(first + i), r);
        const std::array<float, synth::kEyeChannelCount> truth =
            synth::eyeChannels(session.eyes(first + i));
        for (std::size_t e = 0; e < layout.eyes.size(); ++e) {
            const synth::EyeSide side = synthSide(layout.eyes[e].side);
            const float* t = &truth[static_cast<std::size_t>(side) * 7];
            const float* m = &r.eye_weights[e * kEyeChannelsPerEye];
            blink[e][static_cast<std::size_t>(i)] = m[Blink];
            sb += std::pow(m[Blink] - t[0], 2);
            ss += std::pow(m[Squint] - t[5], 2);
            sw += std::pow(m[Wide] - t[6], 2);
            ++nb;
            const synth::EyeState& s = session.eyes(first + i)[side];
            // Gaze over the calibrated range, on open eyes.
            if (s.blink < 0.2F && std::abs(s.yaw * kDeg) <= 25.0 && s.pitch * kDeg <= 15.0 &&
                s.pitch * kDeg >= -20.0) {
                sy += std::pow((r.eye_angles[e * 2] - s.yaw) * kDeg, 2);
                sp += std::pow((r.eye_angles[e * 2 + 1] - s.pitch) * kDeg, 2);
                for (const int c : {1, 2, 3, 4}) sl += std::pow(m[c] - t[c], 2);
                ++nl;
            }
        }
    }
    f.blink_rmse = std::sqrt(sb / nb);
    f.squint_rmse = std::sqrt(ss / nb);
    f.wide_rmse = std::sqrt(sw / nb);
    f.yaw_rms = std::sqrt(sy / std::max(1, nl));
    f.pitch_rms = std::sqrt(sp / std::max(1, nl));
    f.look_rmse = std::sqrt(sl / std::max(1, 4 * nl));
    f.gaze_frames = nl;
    // Blinks: each of the truth's in the performance is found when eyeBlink reaches 0.5 in it
    // (or the frame after: the lids' measurement is of the frame, the truth's closure too).
    std::vector<char> in_blink(static_cast<std::size_t>(n), 0);
    for (const synth::BlinkEvent& b : session.blinks()) {
        if (b.first < first) continue;
        for (std::size_t e = 0; e < layout.eyes.size(); ++e) {
            ++f.blinks;
            float peak = 0.0F;
            for (int i = b.first - first; i <= b.last - first + 1 && i < n; ++i) {
                peak = std::max(peak, blink[e][static_cast<std::size_t>(i)]);
            }
            f.found += peak >= 0.5F ? 1 : 0;
            if (peak < 0.5F) {
                float tpeak = 0.0F;
                for (int i = b.first; i <= b.last; ++i) {
                    tpeak = std::max(tpeak, session.eyes(i)[synthSide(layout.eyes[e].side)].blink);
                }
                std::printf("missed blink %d-%d eye %zu: truth peak %.2f (event %.2f), measured %.2f\n",
                            b.first, b.last, e, tpeak, b.peak, peak);
            }
        }
        for (int i = b.first - first - 2; i <= b.last - first + 2; ++i) {
            if (i >= 0 && i < n) in_blink[static_cast<std::size_t>(i)] = 1;
        }
    }
    // False blinks: runs of eyeBlink >= 0.5 outside every blink (and 2 frames around).
    for (std::size_t e = 0; e < layout.eyes.size(); ++e) {
        bool open = true;
        for (int i = 0; i < n; ++i) {
            const bool closed = blink[e][static_cast<std::size_t>(i)] >= 0.5F &&
                                in_blink[static_cast<std::size_t>(i)] == 0;
            if (closed && open) ++f.false_blinks;
            open = !closed;
        }
    }
    std::printf("eyes: %d/%d blinks found, %d false; eyeBlink RMSE %.3f; gaze RMS yaw %.2f "
                "pitch %.2f deg over %d eye-frames, eyeLook* RMSE %.3f; squint %.3f wide %.3f\n",
                f.found, f.blinks, f.false_blinks, f.blink_rmse, f.yaw_rms, f.pitch_rms,
                f.gaze_frames, f.look_rmse, f.squint_rmse, f.wide_rmse);
    return f;
}

Config shippedConfig() { return loadConfig(FACEBOX_SOURCE_DIR "/config/facebox.toml"); }

TEST(EyeChannels, CalibratedSynthMeetsTheBlinkAndGazeTargets) {
    FACEBOX_SKIP_UNDER_SANITIZER();  // a minute of footage; the EyeSolver tests run there
    const Config config = shippedConfig();
    SynthOptions o;
    o.performance_frames = 1800;  // a minute at 30 fps: ~17 blinks
    SynthSession session(config.layout, o);
    ASSERT_EQ(session.schedule().eye_steps.size(), 7U);
    Profile profile;
    const Figures f = run(config, session, &profile);
    ASSERT_EQ(profile.eyes.size(), 2U);
    for (const std::string& w : profile.quality.warnings) ADD_FAILURE() << "warning: " << w;
    EXPECT_GE(f.blinks, 20);
    EXPECT_GE(f.found, static_cast<int>(std::ceil(0.98 * f.blinks)));
    EXPECT_EQ(f.false_blinks, 0);
    EXPECT_LE(f.blink_rmse, 0.08);
    EXPECT_LE(f.yaw_rms, 2.0);
    EXPECT_LE(f.pitch_rms, 2.0);
    EXPECT_LE(f.look_rmse, 0.05);
}


// ---------------------------------------------------------------------------------------------
// The map on its own, from made-up calibrations.

// Two eyes whose windows are centred on (100, 50), where tiltedEye() puts the pupil.
Layout twoEyes() {
    Layout l;
    l.markers.push_back(MarkerDef{});
    l.markers[0].at = {100.0F, 20.0F};
    l.eyes.push_back(EyeDef{EyeSide::Left, {0}, {0.0F, 30.0F}, 96, 64});
    l.eyes.push_back(EyeDef{EyeSide::Right, {0}, {0.0F, 30.0F}, 96, 64});
    return l;
}

EyeSample sample(Vec2 pupil, float upper, float lower, float found = 1.0F) {
    return {pupil, upper, lower, 10.0F, found, 20};
}

// An eye at (100, 50) seen by a camera rolled 10 degrees, nasal and temporal scales apart.
EyeProfile tiltedEye(EyeSide side) {
    EyeProfile p;
    p.side = side;
    const Vec2 c{100.0F, 50.0F};
    const float a = 10.0F / 57.29578F;
    const auto rot = [&](Vec2 v) {
        return Vec2{c.x + std::cos(a) * v.x - std::sin(a) * v.y,
                    c.y + std::sin(a) * v.x + std::cos(a) * v.y};
    };
    p.rest = sample(c, 36.0F, 64.0F);
    p.steps[0] = sample(rot({12.0F, 0.0F}), 36.5F, 63.5F);   // left: toward +x
    p.steps[1] = sample(rot({-10.0F, 0.0F}), 36.5F, 63.5F);  // right
    p.steps[2] = sample(rot({0.0F, -7.0F}), 33.0F, 62.0F);   // up
    p.steps[3] = sample(rot({0.0F, 9.0F}), 40.0F, 66.5F);    // down
    p.steps[4] = sample(c, 52.0F, 55.0F, 0.0F);              // closed
    p.steps[5] = sample(c, 31.0F, 64.0F);                    // wide
    p.steps[6] = sample(c, 38.0F, 59.0F);                    // squint
    return p;
}

EyeObservation seen(Vec2 pupil, float upper, float lower, bool found = true) {
    EyeObservation o;
    o.pupil = pupil;
    o.upper_lid = upper;
    o.lower_lid = lower;
    o.aperture = lower - upper;
    o.found = found;
    o.confidence = found ? 1.0F : 0.0F;
    return o;
}

TEST(EyeSolver, EachQuadrantMapsTheCalibratedLooksToTheirAngles) {
    const Layout layout = twoEyes();
    EyeParams params;
    params.smoothing = false;
    EyeSolver solver(layout, params);
    const std::vector<EyeProfile> eyes = {tiltedEye(EyeSide::Left), tiltedEye(EyeSide::Right)};
    solver.setProfile(eyes);
    ASSERT_TRUE(solver.calibrated());
    std::vector<float> channels(14), angles(4);
    const double side = 25.0, up = 15.0, down = 20.0;
    // Each look step's own pupil gives its mark's angle; halfway in two directions, the sines.
    struct Case {
        int h, v;
        float a, b;
        double yaw, pitch;  // degrees
    };
    const auto deg = [](double sine) { return std::asin(sine) * kDeg; };
    const double pitch_half_up = deg(0.5 * std::sin(up / kDeg));
    const double pitch_half_down = -deg(0.5 * std::sin(down / kDeg));
    for (const Case& c : {Case{0, 2, 1.0F, 0.0F, side, 0.0}, Case{1, 3, 1.0F, 0.0F, -side, 0.0},
                          Case{0, 2, 0.0F, 1.0F, 0.0, up}, Case{0, 3, 0.0F, 1.0F, 0.0, -down},
                          Case{0, 2, 0.5F, 0.5F, deg(0.5 * std::sin(side / kDeg) /
                                                      std::cos(pitch_half_up / kDeg)),
                               pitch_half_up},
                          Case{1, 3, 0.5F, 0.5F, -deg(0.5 * std::sin(side / kDeg) /
                                                       std::cos(pitch_half_down / kDeg)),
                               pitch_half_down}}) {
        const EyeProfile& p = eyes[0];
        const Vec2 dh = p.steps[static_cast<std::size_t>(c.h)].pupil - p.rest.pupil;
        const Vec2 dv = p.steps[static_cast<std::size_t>(c.v)].pupil - p.rest.pupil;
        const Vec2 at = p.rest.pupil + c.a * dh + c.b * dv;
        const std::vector<EyeObservation> obs = {seen(at, 36.0F, 64.0F), seen(at, 36.0F, 64.0F)};
        solver.solve(obs, Similarity{}, 0, channels, angles);
        SCOPED_TRACE("case " + std::to_string(c.h) + "," + std::to_string(c.v));
        EXPECT_NEAR(angles[0] * kDeg, c.yaw, 0.05);
        EXPECT_NEAR(angles[1] * kDeg, c.pitch, 0.05);
        // ARKit's meaning: the left eye turned to the actor's left looks out, the right eye in.
        const double full = params.look_full_deg;
        EXPECT_NEAR(channels[LookOut], std::clamp(c.yaw / full, 0.0, 1.0), 1e-3);
        EXPECT_NEAR(channels[LookIn], std::clamp(-c.yaw / full, 0.0, 1.0), 1e-3);
        EXPECT_NEAR(channels[7 + LookIn], std::clamp(c.yaw / full, 0.0, 1.0), 1e-3);
        EXPECT_NEAR(channels[7 + LookOut], std::clamp(-c.yaw / full, 0.0, 1.0), 1e-3);
        EXPECT_NEAR(channels[LookUp], std::clamp(c.pitch / full, 0.0, 1.0), 1e-3);
        EXPECT_NEAR(channels[LookDown], std::clamp(-c.pitch / full, 0.0, 1.0), 1e-3);
    }
}

TEST(EyeSolver, LidsSplitIntoBlinkWideAndSquintAndAClosedEyeHoldsItsGaze) {
    const Layout layout = twoEyes();
    EyeParams params;
    params.smoothing = false;
    EyeSolver solver(layout, params);
    const std::vector<EyeProfile> eyes = {tiltedEye(EyeSide::Left), tiltedEye(EyeSide::Right)};
    solver.setProfile(eyes);
    std::vector<float> c(14), angles(4);
    const auto run = [&](const EyeObservation& o) {
        const std::vector<EyeObservation> obs = {o, o};
        solver.solve(obs, Similarity{}, 0, c, angles);
    };
    run(seen({100, 50}, 36.0F, 64.0F));  // rest
    for (const int k : {Blink, Squint, Wide}) EXPECT_NEAR(c[k], 0.0F, 1e-4);
    run(seen({100, 50}, 44.0F, 59.5F));  // half closed
    EXPECT_NEAR(c[Blink], 0.5F, 0.02F);
    EXPECT_NEAR(c[Squint], 0.0F, 0.02F);
    run(seen({100, 50}, 31.0F, 64.0F));  // wide
    EXPECT_NEAR(c[Wide], 1.0F, 0.02F);
    EXPECT_NEAR(c[Blink], 0.0F, 1e-4);
    run(seen({100, 50}, 38.0F, 59.0F));  // squint
    EXPECT_NEAR(c[Squint], 1.0F, 0.02F);
    EXPECT_NEAR(c[Blink], 0.0F, 0.02F);
    // Looking down lowers the open lids (as the down step showed): not a blink.
    const Vec2 down = eyes[0].steps[3].pupil;
    run(seen(down, 40.0F, 66.5F));
    EXPECT_NEAR(c[Blink], 0.0F, 0.02F);
    EXPECT_NEAR(c[Squint], 0.0F, 0.02F);
    const float pitch = angles[1];
    EXPECT_LT(pitch, -0.3F);
    // Closed from there: the blink in full, the gaze held where it was.
    run(seen(down, 52.0F, 55.0F, false));
    EXPECT_NEAR(c[Blink], 1.0F, 0.02F);
    EXPECT_FLOAT_EQ(angles[1], pitch);
}

// A "pupil" four times further out than the look-left mark (a brow or a shadow the
// measurement took for one) is not a gaze: the last one holds.
TEST(EyeSolver, APupilFarOutsideTheCalibratedRangeHoldsTheGaze) {
    const Layout layout = twoEyes();
    EyeParams params;
    params.smoothing = false;
    EyeSolver solver(layout, params);
    const std::vector<EyeProfile> eyes = {tiltedEye(EyeSide::Left), tiltedEye(EyeSide::Right)};
    solver.setProfile(eyes);
    std::vector<float> c(14), angles(4);
    const Vec2 rest = eyes[0].rest.pupil;
    const Vec2 half = rest + 0.5F * (eyes[0].steps[0].pupil - rest);
    std::vector<EyeObservation> obs = {seen(half, 36.0F, 64.0F), seen(half, 36.0F, 64.0F)};
    solver.solve(obs, Similarity{}, 0, c, angles);
    const float yaw = angles[0];
    EXPECT_GT(yaw, 0.15F);
    obs[0] = seen(rest + 4.0F * (eyes[0].steps[0].pupil - rest), 36.0F, 64.0F);
    solver.solve(obs, Similarity{}, 0, c, angles);
    EXPECT_EQ(angles[0], yaw) << "held";
    obs[0] = seen(rest + 1.5F * (eyes[0].steps[0].pupil - rest), 36.0F, 64.0F);
    solver.solve(obs, Similarity{}, 0, c, angles);
    EXPECT_GT(angles[0], 0.5F) << "beyond the mark, within reason: followed";
}

TEST(EyeSolver, WithoutEyeStepsATypicalEyeAndAWarningAndOtherEyesAreIgnored) {
    const Layout layout = twoEyes();
    EyeParams params;
    params.smoothing = false;
    EyeProfile rest_only;
    rest_only.side = EyeSide::Left;
    rest_only.rest = sample({100, 50}, 36.0F, 64.0F);
    EyeProfile right = rest_only;
    right.side = EyeSide::Right;
    const std::vector<EyeProfile> eyes = {rest_only, right};
    const std::vector<std::string> warnings = assessEyes(layout, eyes);
    ASSERT_EQ(warnings.size(), 2U);
    EXPECT_NE(warnings[0].find("left eye: no eye steps calibrated"), std::string::npos);
    EyeSolver solver(layout, params);
    solver.setProfile(eyes);
    std::vector<float> c(14), angles(4);
    const std::vector<EyeObservation> obs = {seen({106, 50}, 52.0F, 55.0F, true),
                                             seen({106, 50}, 36.0F, 64.0F)};
    solver.solve(obs, Similarity{}, 0, c, angles);
    EXPECT_GT(angles[0], 0.1F) << "6 px toward +x: toward the actor's left";
    EXPECT_GT(c[Blink], 0.6F) << "the typical eye closes a little further";
    EXPECT_LT(c[7 + Blink], 0.05F);
    // A profile whose eyes are not the layout's (sides swapped): no eye channels at all.
    const std::vector<EyeProfile> swapped = {right, rest_only};
    solver.setProfile(swapped);
    EXPECT_FALSE(solver.calibrated());
    solver.solve(obs, Similarity{}, 0, c, angles);
    for (const float v : c) EXPECT_EQ(v, 0.0F);
}

TEST(EyeSolver, TheQualityReportNamesTheEyeStepsThatWentWrong) {
    const Layout layout = twoEyes();
    EyeProfile p = tiltedEye(EyeSide::Left);
    p.steps[2].found = 0.7F - 0.4F;      // up: pupil lost in 70 % of the frames
    p.steps[1].pupil = p.rest.pupil + Vec2{1.0F, 0.0F};  // right: barely moved, the wrong way
    p.steps[4].upper_lid = 38.0F;        // closed: the lids hardly closed
    const std::vector<EyeProfile> eyes = {p, tiltedEye(EyeSide::Right)};
    const std::vector<std::string> w = assessEyes(layout, eyes);
    const auto has = [&](const std::string& text) {
        return std::any_of(w.begin(), w.end(),
                           [&](const std::string& s) { return s.find(text) != std::string::npos; });
    };
    EXPECT_TRUE(has("left eye: pupil not found in 70 % of the look-up frames"));
    EXPECT_TRUE(has("left eye: the look-right step moved the pupil only 1.0 px"));
    EXPECT_TRUE(has("left eye: closed, the lids are still"));
    EXPECT_EQ(w.size(), 3U) << "the right eye is fine";
    // A window placed off the eye (on the brow, say).
    Layout off = layout;
    off.eyes[1].offset = {0.0F, 60.0F};
    const std::vector<std::string> w2 = assessEyes(off, eyes);
    EXPECT_TRUE(std::any_of(w2.begin(), w2.end(), [](const std::string& s) {
        return s.find("right eye: at rest the pupil is 0, -30 px from its window's centre") !=
               std::string::npos;
    }));
}

TEST(EyeSolver, SmoothingKeepsASaccadeFastAndCalmsAFixation) {
    const Layout layout = twoEyes();
    EyeParams params;  // the defaults: One Euro on
    EyeSolver solver(layout, params);
    const std::vector<EyeProfile> eyes = {tiltedEye(EyeSide::Left), tiltedEye(EyeSide::Right)};
    solver.setProfile(eyes);
    std::vector<float> c(14), angles(4);
    const Vec2 rest = eyes[0].rest.pupil;
    const Vec2 left = eyes[0].steps[0].pupil;
    std::int64_t t = 0;
    // A fixation with 0.3 px of jitter: the yaw's spread drops.
    double raw_sq = 0, smooth_sq = 0;
    for (int f = 0; f < 120; ++f, t += 16'666'667) {
        const float j = (f % 2 == 0 ? 0.3F : -0.3F);
        const Vec2 at{rest.x + j, rest.y};
        const std::vector<EyeObservation> obs = {seen(at, 36.0F, 64.0F), seen(at, 36.0F, 64.0F)};
        solver.solve(obs, Similarity{}, t, c, angles);
        if (f >= 60) {
            smooth_sq += std::pow(angles[0] * kDeg, 2);
            raw_sq += std::pow(std::asin(j / 12.0F * std::sin(25.0 / kDeg)) * kDeg, 2);
        }
    }
    EXPECT_LT(std::sqrt(smooth_sq), 0.5 * std::sqrt(raw_sq));
    // A 25-degree saccade over 3 frames: within 2 degrees of the target two frames later.
    for (int f = 1; f <= 5; ++f, t += 16'666'667) {
        const float a = std::min(1.0F, static_cast<float>(f) / 3.0F);
        const Vec2 at = rest + a * (left - rest);
        const std::vector<EyeObservation> obs = {seen(at, 36.0F, 64.0F), seen(at, 36.0F, 64.0F)};
        solver.solve(obs, Similarity{}, t, c, angles);
    }
    EXPECT_NEAR(angles[0] * kDeg, 25.0, 2.0);
}

}  // namespace
}  // namespace facebox
