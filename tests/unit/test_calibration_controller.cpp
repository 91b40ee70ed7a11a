// Live calibration controller: the button/HTTP sequence, captures as means of tracked frames,
// back and reset, refused actions, failed captures, and the animated weights.
#include <gtest/gtest.h>

#include "firmware-app/daemon/calibration_controller.hpp"

namespace facebox {
namespace {

// Two regions, three groups: brows (upper), jaw_open and smile (lower, two blendshapes).
Layout testLayout() {
    Layout l;
    l.regions = {"upper", "lower"};
    const char* names[] = {"brow", "chin", "lip"};
    for (int i = 0; i < 3; ++i) {
        l.markers.push_back(MarkerDef{names[i], MarkerColor::Blue, {100.0F * i, 50.0F}, 20, 20,
                                      i == 0 ? 0 : 1});
    }
    l.groups = {{"brows_up", 0}, {"jaw_open", 1}, {"smile", 1}};
    l.blendshapes = {{"browInnerUp", 0, {1, 0, 0}},
                     {"jawOpen", 1, {0, 1, 1}},
                     {"mouthSmileLeft", 2, {0, 0.5F, 1}},
                     {"mouthSmileRight", 2, {0, 0.5F, 0}}};
    return l;
}

class Feeder {
public:
    explicit Feeder(const Layout& l) : result_{} {
        result_.markers.resize(l.markers.size());
        result_.undistorted.resize(l.markers.size());
        result_.weights.resize(l.blendshapes.size());
    }
    // One frame with every marker at `at` + offset (lost ones flagged).
    FrameResult& frame(CalibrationController& c, Vec2 offset, std::vector<bool> lost = {}) {
        for (std::size_t m = 0; m < result_.markers.size(); ++m) {
            result_.markers[m].pos = Vec2{100.0F * static_cast<float>(m), 50.0F} + offset;
            result_.markers[m].lost = m < lost.size() && lost[m];
        }
        result_.undistorted = result_.markers;  // no lens: the same (calibration reads these)
        result_.timestamp_ns = t_ns_;
        t_ns_ += 33'333'333;
        std::fill(result_.weights.begin(), result_.weights.end(), 0.7F);
        result_.solved = true;
        c.onFrame(result_);
        return result_;
    }

private:
    FrameResult result_;
    std::int64_t t_ns_ = 0;
};

TEST(CalibrationController, FullSequenceBuildsAProfile) {
    const Layout l = testLayout();
    CalibrationController c(l, 5);
    Feeder f(l);
    EXPECT_FALSE(c.active());
    EXPECT_FALSE(c.apply(CalibrationAction::Pose).ok());  // POSE before REST is refused
    EXPECT_TRUE(c.apply(CalibrationAction::Rest).ok());
    EXPECT_TRUE(c.status().capturing);
    for (int i = 0; i < 5; ++i) f.frame(c, {0, static_cast<float>(i % 2)});  // rest: mean y + 0.4
    CalibrationStatus s = c.status();
    EXPECT_FALSE(s.capturing);
    EXPECT_EQ(s.step, 1);
    EXPECT_EQ(s.steps, 4);
    EXPECT_EQ(s.group, "brows_up");
    ASSERT_EQ(s.blendshapes.size(), 1U);
    EXPECT_NE(s.instruction.find("brows_up"), std::string::npos);
    const Vec2 offsets[] = {{0, -10}, {0, 20}, {8, 0}};
    for (const Vec2& o : offsets) {
        ASSERT_TRUE(c.apply(CalibrationAction::Pose).ok());
        EXPECT_FALSE(c.apply(CalibrationAction::Pose).ok()) << "refused while capturing";
        for (int i = 0; i < 5; ++i) f.frame(c, o);
    }
    EXPECT_FALSE(c.active());
    std::optional<Profile> p = c.takeProfile();
    ASSERT_TRUE(p.has_value());
    EXPECT_FALSE(c.takeProfile().has_value()) << "handed out once";
    EXPECT_NEAR(p->rest[1].y, 50.4F, 1e-4F);
    EXPECT_NEAR(p->poses[1][1].y, 70.0F, 1e-4F);
    EXPECT_NEAR(p->poses[2][2].x, 208.0F, 1e-4F);
    EXPECT_EQ(p->groups.size(), 3U);
}

TEST(CalibrationController, BackRedoesThePreviousGroupAndResetAbandons) {
    const Layout l = testLayout();
    CalibrationController c(l, 2);
    Feeder f(l);
    c.apply(CalibrationAction::Rest);
    f.frame(c, {});
    f.frame(c, {});
    c.apply(CalibrationAction::Pose);  // brows_up
    f.frame(c, {0, -5});
    f.frame(c, {0, -5});
    EXPECT_EQ(c.status().group, "jaw_open");
    EXPECT_TRUE(c.apply(CalibrationAction::Back).ok());
    EXPECT_EQ(c.status().group, "brows_up");
    EXPECT_TRUE(c.apply(CalibrationAction::Back).ok());  // cannot go before the first group
    EXPECT_EQ(c.status().group, "brows_up");
    EXPECT_TRUE(c.apply(CalibrationAction::Reset).ok());
    EXPECT_FALSE(c.active());
    EXPECT_FALSE(c.takeProfile().has_value());
    EXPECT_FALSE(c.apply(CalibrationAction::Back).ok());
}

TEST(CalibrationController, CaptureFailsWhenARegionMarkerIsNeverTracked) {
    const Layout l = testLayout();
    CalibrationController c(l, 3);
    Feeder f(l);
    c.apply(CalibrationAction::Rest);
    for (int i = 0; i < 3; ++i) f.frame(c, {}, {false, true, false});  // chin lost
    CalibrationStatus s = c.status();
    EXPECT_EQ(s.step, 0) << "the rest step stays";
    EXPECT_NE(s.last_error.find("\"chin\""), std::string::npos) << s.last_error;
    c.apply(CalibrationAction::Rest);
    for (int i = 0; i < 3; ++i) f.frame(c, {}, {false, i == 0, false});  // lost once: fine
    EXPECT_EQ(c.status().step, 1);
    EXPECT_EQ(c.status().last_error, "");
    // brows_up only needs the upper region: a lost chin does not fail it.
    c.apply(CalibrationAction::Pose);
    for (int i = 0; i < 3; ++i) f.frame(c, {0, -4}, {false, true, false});
    EXPECT_EQ(c.status().step, 2);
}

TEST(CalibrationController, AnimatesTheCurrentGroupOnly) {
    const Layout l = testLayout();
    CalibrationController c(l, 1);
    Feeder f(l);
    FrameResult& idle = f.frame(c, {});
    EXPECT_TRUE(idle.solved) << "not calibrating: the solve's weights pass through";
    EXPECT_FLOAT_EQ(idle.weights[0], 0.7F);
    c.apply(CalibrationAction::Rest);
    FrameResult& rest = f.frame(c, {});
    EXPECT_FALSE(rest.solved);
    for (float w : rest.weights) EXPECT_EQ(w, 0.0F);
    c.apply(CalibrationAction::Pose);  // brows_up
    f.frame(c, {});
    // Now on jaw_open: jawOpen animates, everything else is 0.
    float peak = 0.0F;
    for (int i = 0; i < 90; ++i) {
        FrameResult& r = f.frame(c, {});
        peak = std::max(peak, r.weights[1]);
        EXPECT_EQ(r.weights[0], 0.0F);
        EXPECT_EQ(r.weights[2], 0.0F);
        EXPECT_EQ(r.weights[3], 0.0F);
    }
    EXPECT_FLOAT_EQ(peak, 1.0F);
}

TEST(CalibrationController, AnimationCycle) {
    EXPECT_FLOAT_EQ(CalibrationController::animationLevel(0.0), 0.0F);
    EXPECT_FLOAT_EQ(CalibrationController::animationLevel(0.4), 0.5F);
    EXPECT_FLOAT_EQ(CalibrationController::animationLevel(1.0), 1.0F);
    EXPECT_NEAR(CalibrationController::animationLevel(1.8), 0.5F, 1e-5F);
    EXPECT_FLOAT_EQ(CalibrationController::animationLevel(2.4), 0.0F);
    EXPECT_NEAR(CalibrationController::animationLevel(2.6 + 0.4), 0.5F, 1e-5F);  // loops
}

}  // namespace
}  // namespace facebox
