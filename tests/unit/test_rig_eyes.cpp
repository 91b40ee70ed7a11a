// The rig synth's eyes (hal/synth/rig_session.hpp, rig_render.hpp) on the Face Cap head (Face
// Cap by Bannaflak, https://www.bannaflak.com/face-cap): an eyeball behind each eye opening,
// the lids moving as the recorded performance's eye targets say, and the eye truth from the
// same weights. A short session (quick calibration with the seven eye steps, the first 7 s of
// the recorded performance at 60 fps: its one blink, a left-eye wink at 6.5 s, and its wide
// eyes) is calibrated with facebox's own offline calibration, then the performance is run
// through the pipeline and the eye channels and angles are held against the truth. The
// figures are printed; the bounds are today's figures with a little headroom (regression
// bounds, not targets). The rig folder is FACEBOX_RIG_DIR, else ../shared/data/facecap beside
// the source tree; the tests skip when it is missing. FACEBOX_RIG_EYES_DUMP=1 prints every
// performance frame's measured eye next to its truth.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "../support/rig_dir.hpp"
#include "../support/sanitizers.hpp"
#include "firmware-app/cli/offline.hpp"
#include "firmware-app/config/config.hpp"
#include "hal/synth/rig_render.hpp"
#include "hal/synth/rig_session.hpp"
#include "pipeline/eye_solver.hpp"
#include "pipeline/pipeline.hpp"
#include "test_frames.hpp"

namespace facebox {
namespace {

namespace fs = std::filesystem;
using testing::yuyvView;

constexpr double kDeg = 57.29577951308232;

using testing::rigDir;

Config shippedConfig() { return loadConfig(FACEBOX_SOURCE_DIR "/config/facebox.toml"); }

RigSynthOptions quickOptions(double seconds) {
    RigSynthOptions o;
    o.rig_dir = rigDir();
    o.rest_frames = 8;
    o.ramp_frames = 3;
    o.hold_frames = 5;
    o.performance_seconds = seconds;
    return o;
}

// Renders frames on demand (calibrateFromSource reads them in order; the replay by index).
class RigFrames final : public FrameSource {
  public:
    explicit RigFrames(RigSession& s) : session_(s) {
        info_.width = s.options().width;
        info_.height = s.options().height;
        info_.fps = s.options().fps;
        info_.description = "rig synth";
        buffer_.resize(static_cast<std::size_t>(info_.width) * info_.height * 2);
    }
    ReadStatus read(FrameView& out) override {
        if (next_ >= session_.frameCount()) return ReadStatus::End;
        out = view(next_);
        ++next_;
        return ReadStatus::Ok;
    }
    [[nodiscard]] const SourceInfo& info() const override { return info_; }
    FrameView view(int i) {
        const auto t0 = std::chrono::steady_clock::now();
        session_.render(i, buffer_);
        seconds_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        ++rendered_;
        FrameView v = yuyvView(buffer_, info_.width, info_.height);
        v.sequence = static_cast<std::uint64_t>(i);
        v.timestamp_ns = static_cast<std::int64_t>(i * 1e9 / info_.fps);
        return v;
    }
    [[nodiscard]] double msPerFrame() const { return 1000.0 * seconds_ / std::max(1, rendered_); }

  private:
    RigSession& session_;
    SourceInfo info_;
    std::vector<std::uint8_t> buffer_;
    int next_ = 0;
    int rendered_ = 0;
    double seconds_ = 0.0;
};

synth::EyeSide synthSide(EyeSide s) {
    return s == EyeSide::Left ? synth::EyeSide::Left : synth::EyeSide::Right;
}

TEST(RigEyes, TruthChannelsAreTheEyeTargetsAndTheStateReproducesThem) {
    REQUIRE_RIG();
    const Config config = shippedConfig();
    RigSynthOptions o = quickOptions(11.0);  // the whole recording
    o.width = 320;                           // no frames are rendered here
    o.height = 180;
    RigSession s(config.layout, o);
    ASSERT_EQ(s.schedule().eye_steps.size(), 7U);
    ASSERT_EQ(s.layout().eyes.size(), 2U);
    int both = 0;
    int frames = 0;
    for (int f = 0; f < s.frameCount(); ++f) {
        const auto truth = s.eyeChannels(f);
        const auto from_state = synth::eyeChannels(s.eyes(f));
        for (int side = 0; side < 2; ++side) {
            const float* t = &truth[static_cast<std::size_t>(side) * 7];
            const float* e = &from_state[static_cast<std::size_t>(side) * 7];
            // Blink, squint, wide: always the same.
            for (const int c : {0, 5, 6}) ASSERT_NEAR(e[c], t[c], 1e-6F) << "frame " << f;
            // The looks: the same where In/Out and Up/Down are not both above 0.
            if ((t[2] == 0.0F || t[3] == 0.0F) && (t[1] == 0.0F || t[4] == 0.0F)) {
                for (const int c : {1, 2, 3, 4}) ASSERT_NEAR(e[c], t[c], 2e-6F) << "frame " << f;
            } else {
                ++both;
            }
            ++frames;
        }
    }
    std::printf("rig eyes: In/Out or Up/Down both above 0 in %d of %d eye-frames\n", both, frames);
    // The eye steps' holds: the targets as scheduled; the look left turns toward +x.
    const SynthSchedule& sc = s.schedule();
    const int left = (sc.eye_steps[0].first + sc.eye_steps[0].last) / 2;
    EXPECT_NEAR(s.eyes(left).eye[0].yaw * kDeg, 25.0, 1e-3);
    EXPECT_NEAR(s.eyeChannels(left)[3], 25.0 / 30.0, 1e-5);  // eyeLookOutLeft
    EXPECT_NEAR(s.eyeChannels(left)[9], 25.0 / 30.0, 1e-5);  // eyeLookInRight
    EXPECT_GT(s.eyeTruth(left, synth::EyeSide::Left).pupil.x,
              s.eyeTruth(sc.rest.first, synth::EyeSide::Left).pupil.x + 1.0F);
    const int closed = (sc.eye_steps[4].first + sc.eye_steps[4].last) / 2;
    EXPECT_FLOAT_EQ(s.eyeChannels(closed)[0], 1.0F);
    EXPECT_FLOAT_EQ(s.eyeChannels(closed)[7], 1.0F);
    // The recording's blinks: its left-eye wink at ~6.5 s.
    ASSERT_FALSE(s.blinks().empty());
    EXPECT_NEAR((s.blinks()[0].first - sc.performance_start) / o.fps, 6.45, 0.15);
    // The [[eye]] windows cover the openings: at least the shipped size, centred on the pupil.
    for (const EyeDef& e : s.layout().eyes) {
        Vec2 mean{0.0F, 0.0F};
        for (const int a : e.anchors) mean = mean + s.layout().markers[static_cast<std::size_t>(a)].at;
        mean = (1.0F / static_cast<float>(e.anchors.size())) * mean;
        const Vec2 c = mean + e.offset;
        const Vec2 pupil = s.eyeTruth(sc.rest.first, synthSide(e.side)).pupil;
        EXPECT_NEAR(c.x, pupil.x, 0.05F * static_cast<float>(e.window_w));
        EXPECT_NEAR(c.y, pupil.y, 0.1F * static_cast<float>(e.window_h));
        EXPECT_GE(e.window_w, 112);
        EXPECT_GE(e.window_h, 72);
    }
}

// The eyes are ray-cast: RigCamera::ray() inverts project() (slip, distortion, pinhole).
TEST(RigEyes, TheCameraRayInvertsTheProjection) {
    synth::RigCamera cam;
    cam.tilt_deg = 12.0;
    cam.lens = {-0.25, 0.08, 0.002, -0.001, 0.01};
    cam.slip_dx = 9.0;
    cam.slip_dy = -5.0;
    cam.slip_deg = 3.0;
    for (const Eigen::Vector3f& p :
         {Eigen::Vector3f(0.037F, 0.024F, 0.04F), Eigen::Vector3f(-0.06F, -0.07F, 0.02F),
          Eigen::Vector3f(0.0F, 0.1F, 0.0F)}) {
        const Eigen::Vector3f d = cam.toWorldDirection(cam.ray(cam.projectWorld(p))).normalized();
        const Eigen::Vector3f want = (p - cam.position()).normalized();
        EXPECT_LT((d - want).norm(), 2e-5F) << p.transpose();
    }
}

// The picture the eye measurement needs (pipeline/eyes.hpp: the sclera brighter than the skin
// around the eye, the iris and pupil dark) and what the eyes cost to render.
TEST(RigEyes, TheScleraIsBrighterThanTheSkinAndThePupilIsDark) {
    REQUIRE_RIG();
    const Config config = shippedConfig();
    std::vector<double> ms;
    for (const bool eyes : {false, true}) {
        RigSynthOptions o = quickOptions(0.5);
        o.eyes = eyes;
        RigSession s(config.layout, o);
        std::vector<std::uint8_t> frame(static_cast<std::size_t>(o.width) * o.height * 2);
        const int rest = s.schedule().rest.first;
        double best = 1e9;  // the quickest of 10 renders: the machine may be busy
        for (int k = 0; k < 10; ++k) {
            const auto t0 = std::chrono::steady_clock::now();
            s.render(rest, frame);
            best = std::min(best, 1000.0 * std::chrono::duration<double>(
                                               std::chrono::steady_clock::now() - t0)
                                               .count());
        }
        ms.push_back(best);
        if (!eyes) continue;
        const auto luma = [&](Vec2 p, int r) {  // mean over a (2r+1)^2 square
            double sum = 0;
            int n = 0;
            for (int dy = -r; dy <= r; ++dy) {
                for (int dx = -r; dx <= r; ++dx) {
                    const int x = static_cast<int>(std::lround(p.x)) + dx;
                    const int y = static_cast<int>(std::lround(p.y)) + dy;
                    sum += frame[(static_cast<std::size_t>(y) * o.width + x) * 2];
                    ++n;
                }
            }
            return sum / n;
        };
        for (const synth::EyeSide side : {synth::EyeSide::Left, synth::EyeSide::Right}) {
            const Vec2 pupil = s.eyeTruth(rest, side).pupil;
            // The sclera between the iris and the corners: ~33 px either side at this framing;
            // the skin 30 px below the pupil (the lower lid's cheek).
            const double sclera = std::max(luma({pupil.x - 30.0F, pupil.y}, 1),
                                           luma({pupil.x + 30.0F, pupil.y}, 1));
            const double skin = luma({pupil.x, pupil.y + 30.0F}, 2);
            const double dark = luma(pupil, 1);
            std::printf("rig eyes: %s eye at rest: pupil luma %.0f, sclera %.0f, skin %.0f\n",
                        side == synth::EyeSide::Left ? "left" : "right", dark, sclera, skin);
            EXPECT_LT(dark, 40.0);
            EXPECT_GT(sclera, skin + 20.0);
        }
    }
    std::printf("rig eyes: render %.1f ms/frame without eyes, %.1f with (1280x720)\n", ms[0],
                ms[1]);
    // Through a distorting lens and a slipped helmet the ball is cast through the inverse of
    // the same camera: the pupil is still where its truth says (looking left, to be off-axis).
    RigSynthOptions o = quickOptions(0.5);
    o.lens = {-0.25, 0.08, 0.002, -0.001, 0.0};
    o.slip_px = 12.0;
    o.slip_deg = 3.0;
    RigSession s(config.layout, o);
    std::vector<std::uint8_t> frame(static_cast<std::size_t>(o.width) * o.height * 2);
    const int left = (s.schedule().eye_steps[0].first + s.schedule().eye_steps[0].last) / 2;
    s.render(left, frame);
    for (const synth::EyeSide side : {synth::EyeSide::Left, synth::EyeSide::Right}) {
        const Vec2 p = s.eyeTruth(left, side).pupil;
        const int v = frame[(static_cast<std::size_t>(std::lround(p.y)) * o.width +
                             static_cast<std::size_t>(std::lround(p.x))) *
                            2];
        EXPECT_LT(v, 50) << "the pupil's truth pixel, lens and slip";
    }
}

struct Figures {
    int blinks = 0, found = 0, false_blinks = 0, gaze_frames = 0;
    double rest_found = 1.0, open_confidence = 0, blink_rmse = 0, yaw_rms = 0, pitch_rms = 0,
           look_rmse = 0, squint_rmse = 0, wide_rmse = 0, pupil_rms_px = 0, render_ms = 0;
};

TEST(RigEyes, CalibratedRigSessionFindsTheEyesTheBlinkAndTheGaze) {
    FACEBOX_SKIP_UNDER_SANITIZER();  // ~700 rig frames; the other RigEyes tests run there
    REQUIRE_RIG();
    Config config = shippedConfig();
    // 3.0-7.0 s of the recording: its wide eyes, the wink at 6.5 s, the half-closed eye after.
    RigSynthOptions o = quickOptions(4.0);
    o.performance_from_s = 3.0;
    o.look_side_deg = config.pipeline.eyes.look_side_deg;
    o.look_up_deg = config.pipeline.eyes.look_up_deg;
    o.look_down_deg = config.pipeline.eyes.look_down_deg;
    RigSession session(config.layout, o);
    config.layout = session.layout();  // as `facebox synth --rig` writes it
    config.camera.width = o.width;
    config.camera.height = o.height;
    config.camera.fps = o.fps;
    const Layout& layout = config.layout;
    ASSERT_EQ(layout.eyes.size(), 2U);
    RigFrames frames(session);
    const SynthSchedule& sc = session.schedule();
    const Profile profile =
        calibrateFromSource(config, frames, sc.rest, sc.groups, sc.eye_steps, nullptr);
    ASSERT_EQ(profile.eyes.size(), 2U);
    // No eye step went wrong (a closed step whose lids stay apart would say so).
    for (const std::string& w : profile.quality.warnings) {
        std::printf("warning: %s\n", w.c_str());
        EXPECT_EQ(w.find(" eye: "), std::string::npos) << w;
    }
    Figures f;
    for (const EyeProfile& e : profile.eyes) {
        std::printf("profile eye: rest up %.1f lo %.1f found %.2f; closed up %.1f lo %.1f found %.2f; "
                    "wide up %.1f lo %.1f; squint up %.1f lo %.1f\n",
                    e.rest.upper_lid, e.rest.lower_lid, e.rest.found, e.steps[4].upper_lid,
                    e.steps[4].lower_lid, e.steps[4].found, e.steps[5].upper_lid, e.steps[5].lower_lid,
                    e.steps[6].upper_lid, e.steps[6].lower_lid);
    }
    for (const EyeProfile& e : profile.eyes) f.rest_found = std::min<double>(f.rest_found, e.rest.found);
    Pipeline pipeline(layout, config.pipeline);
    pipeline.setProfile(std::make_shared<const Profile>(profile), true);
    FrameResult r = pipeline.makeResult();
    const int first = sc.performance_start;
    const int n = session.frameCount() - first;
    std::vector<std::vector<float>> blink(layout.eyes.size(), std::vector<float>(static_cast<std::size_t>(n)));
    double sb = 0, sy = 0, sp = 0, sl = 0, ss = 0, sw = 0, sc_open = 0, spx = 0;
    int nb = 0, nl = 0, n_open = 0, n_lid = 0;
    double up_sum = 0, up_sq = 0, lo_sq = 0;
    for (int i = 0; i < n; ++i) {
        pipeline.process(frames.view(first + i), r);
        const auto truth = session.eyeChannels(first + i);
        for (std::size_t e = 0; e < layout.eyes.size(); ++e) {
            const synth::EyeSide side = synthSide(layout.eyes[e].side);
            const float* t = &truth[static_cast<std::size_t>(side) * 7];
            const float* m = &r.eye_weights[e * kEyeChannelsPerEye];
            blink[e][static_cast<std::size_t>(i)] = m[Blink];
            if (std::getenv("FACEBOX_RIG_EYES_DUMP") != nullptr) {
                std::printf("dump %d e%zu t=%.2f tb %.2f mb %.2f conf %.2f found %d up %.1f lo %.1f "
                            "px %.1f %.1f\n",
                            i, e, (i) / o.fps + o.performance_from_s, t[0], m[Blink],
                            r.eyes[e].confidence, r.eyes[e].found ? 1 : 0, r.eyes[e].upper_lid,
                            r.eyes[e].lower_lid, r.eyes[e].pupil.x, r.eyes[e].pupil.y);
            }
            sb += std::pow(m[Blink] - t[0], 2);
            ss += std::pow(m[Squint] - t[5], 2);
            sw += std::pow(m[Wide] - t[6], 2);
            ++nb;
            const synth::EyeState& s = session.eyes(first + i)[side];
            if (s.blink < 0.3F) {
                sc_open += r.eyes[e].confidence;
                ++n_open;
            }
            // Gaze over the calibrated range, on open eyes.
            if (s.blink < 0.3F && std::abs(s.yaw * kDeg) <= 25.0 && s.pitch * kDeg <= 15.0 &&
                s.pitch * kDeg >= -20.0) {
                sy += std::pow((r.eye_angles[e * 2] - s.yaw) * kDeg, 2);
                sp += std::pow((r.eye_angles[e * 2 + 1] - s.pitch) * kDeg, 2);
                for (const int c : {1, 2, 3, 4}) sl += std::pow(m[c] - t[c], 2);
                const synth::EyeTruth et = session.eyeTruth(first + i, side);
                const Vec2 d = r.eyes[e].pupil - et.pupil;
                spx += d.x * d.x + d.y * d.y;
                if (std::isfinite(et.upper_lid) && r.eyes[e].found) {
                    const double du = r.eyes[e].upper_lid - et.upper_lid;
                    const double dl = r.eyes[e].lower_lid - et.lower_lid;
                    up_sum += du;
                    up_sq += du * du;
                    lo_sq += dl * dl;
                    ++n_lid;
                }
                ++nl;
            }
        }
    }
    f.render_ms = frames.msPerFrame();
    f.blink_rmse = std::sqrt(sb / nb);
    f.squint_rmse = std::sqrt(ss / nb);
    f.wide_rmse = std::sqrt(sw / nb);
    f.open_confidence = sc_open / std::max(1, n_open);
    f.yaw_rms = std::sqrt(sy / std::max(1, nl));
    f.pitch_rms = std::sqrt(sp / std::max(1, nl));
    f.look_rmse = std::sqrt(sl / std::max(1, 4 * nl));
    f.pupil_rms_px = std::sqrt(spx / std::max(1, nl));
    f.gaze_frames = nl;
    // The lids: the measurement's upper lid is the top of the lash line, the truth's the
    // eyeball's edge below it.
    const double up_mean = up_sum / std::max(1, n_lid);
    const double up_sd = std::sqrt(std::max(0.0, up_sq / std::max(1, n_lid) - up_mean * up_mean));
    const double lo_rms = std::sqrt(lo_sq / std::max(1, n_lid));
    std::printf("rig eyes: lids over %d eye-frames: upper %.2f px from the ball's edge (sd %.2f), "
                "lower RMS %.2f px\n",
                n_lid, up_mean, up_sd, lo_rms);
    EXPECT_GT(n_lid, 300);
    EXPECT_LE(up_sd, 0.6);
    EXPECT_LE(lo_rms, 1.8);
    // Blinks: each recorded blink, per eye whose own eyeBlink reaches 0.8 in it, is found when
    // the measured eyeBlink reaches 0.5 in it (or the frame after).
    std::vector<char> in_blink(static_cast<std::size_t>(n), 0);
    for (const synth::BlinkEvent& b : session.blinks()) {
        for (std::size_t e = 0; e < layout.eyes.size(); ++e) {
            const synth::EyeSide side = synthSide(layout.eyes[e].side);
            float tpeak = 0.0F;
            float peak = 0.0F;
            for (int i = b.first; i <= b.last; ++i) {
                tpeak = std::max(tpeak, session.eyes(i)[side].blink);
            }
            for (int i = b.first - first; i <= b.last - first + 1 && i < n; ++i) {
                peak = std::max(peak, blink[e][static_cast<std::size_t>(i)]);
            }
            std::printf("blink %d-%d (%.2f-%.2f s of the recording) eye %zu: truth peak %.2f, "
                        "measured %.2f\n",
                        b.first, b.last, (b.first - first) / o.fps + o.performance_from_s,
                        (b.last - first) / o.fps + o.performance_from_s, e, tpeak, peak);
            if (tpeak < 0.8F) continue;
            ++f.blinks;
            f.found += peak >= 0.5F ? 1 : 0;
        }
        for (int i = b.first - first - 3; i <= b.last - first + 3; ++i) {
            if (i >= 0 && i < n) in_blink[static_cast<std::size_t>(i)] = 1;
        }
    }
    for (std::size_t e = 0; e < layout.eyes.size(); ++e) {
        bool open = true;
        for (int i = 0; i < n; ++i) {
            const bool closed = blink[e][static_cast<std::size_t>(i)] >= 0.5F &&
                                in_blink[static_cast<std::size_t>(i)] == 0;
            if (closed && open) {
                ++f.false_blinks;
                std::printf("false blink: eye %zu at %.2f s of the recording (truth %.2f)\n", e,
                            i / o.fps + o.performance_from_s,
                            session.eyes(first + i)[synthSide(layout.eyes[e].side)].blink);
            }
            open = !closed;
        }
    }
    std::printf(
        "rig eyes: rest found %.2f, open-eye confidence %.2f; %d/%d blinks found, %d false; "
        "eyeBlink RMSE %.3f; gaze RMS yaw %.2f pitch %.2f deg over %d eye-frames, eyeLook* RMSE "
        "%.3f, pupil RMS %.2f px; squint %.3f wide %.3f; render %.1f ms/frame\n",
        f.rest_found, f.open_confidence, f.found, f.blinks, f.false_blinks, f.blink_rmse,
        f.yaw_rms, f.pitch_rms, f.gaze_frames, f.look_rmse, f.pupil_rms_px, f.squint_rmse,
        f.wide_rmse, f.render_ms);
    // Regression bounds at today's figures (2026-12-18, with the learnt sclera level: rest
    // found 1.00, confidence 0.97, 1/1 blinks, 0 false, eyeBlink RMSE 0.031, yaw 0.55, pitch
    // 0.52 deg, eyeLook 0.013, pupil 1.02 px).
    EXPECT_GE(f.rest_found, 0.95);
    EXPECT_GE(f.open_confidence, 0.9);
    EXPECT_EQ(f.blinks, 1);
    EXPECT_EQ(f.found, f.blinks);
    EXPECT_EQ(f.false_blinks, 0);
    EXPECT_LE(f.blink_rmse, 0.045);
    EXPECT_LE(f.yaw_rms, 0.75);
    EXPECT_LE(f.pitch_rms, 0.7);
    EXPECT_LE(f.look_rmse, 0.02);
    EXPECT_LE(f.pupil_rms_px, 1.4);
}

}  // namespace
}  // namespace facebox
