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
    // The eyes every following frame shows (the controller reads them on the rest and eye steps).
    void setEyes(std::vector<EyeObservation> eyes) {
        result_.eye_weights.assign(eyes.size() * kEyeChannelsPerEye, 0.0F);
        result_.eye_angles.assign(eyes.size() * kEyeAnglesPerEye, 0.0F);
        result_.eyes = std::move(eyes);
    }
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

// With an [[eye]], the seven eye steps follow the groups: each captures the eye's medians, a
// look step that never saw the pupil fails with the eye named and stays, and the eye steps
// animate their channels on the outputs.
TEST(CalibrationController, EyeStepsFollowTheGroupsAndNeedThePupilOnLooks) {
    Layout l = testLayout();
    l.eyes.push_back(EyeDef{EyeSide::Left, {1}, {0.0F, 30.0F}, 96, 64});  // centred on (100, 80)
    CalibrationController c(l, 4);
    Feeder f(l);
    const auto eye = [&](Vec2 pupil, bool found, float upper, float lower) {
        EyeObservation o;
        o.pupil = pupil;
        o.found = found;
        o.confidence = found ? 1.0F : 0.0F;
        o.upper_lid = upper;
        o.lower_lid = lower;
        o.iris_radius = found ? 10.0F : 0.0F;
        f.setEyes({o});
    };
    eye({100, 80}, true, 66, 94);
    ASSERT_TRUE(c.apply(CalibrationAction::Rest).ok());
    for (int i = 0; i < 4; ++i) f.frame(c, {0, 0});
    for (int g = 0; g < 3; ++g) {
        ASSERT_TRUE(c.apply(CalibrationAction::Pose).ok());
        for (int i = 0; i < 4; ++i) f.frame(c, {0, 0});
    }
    CalibrationStatus s = c.status();
    EXPECT_EQ(s.steps, 11);
    EXPECT_EQ(s.step, 4);
    EXPECT_EQ(s.group, "eyes_look_left");
    EXPECT_EQ(s.blendshapes, std::vector<std::string>{"eyeLookOutLeft"});
    EXPECT_NE(s.instruction.find("LEFT"), std::string::npos) << s.instruction;
    // The output shows the pose: eyeLookOutLeft animated, the blendshapes at 0.
    FrameResult shown = makeFrameResult(l);
    for (int i = 0; i < 30; ++i) shown = f.frame(c, {0, 0});
    EXPECT_GT(shown.eye_weights[LookOut], 0.0F);
    EXPECT_EQ(shown.eye_weights[LookIn], 0.0F);
    EXPECT_FALSE(shown.solved);
    // Eyes shut on a look step: refused, the step stays.
    eye({100, 80}, false, 80, 82);
    ASSERT_TRUE(c.apply(CalibrationAction::Pose).ok());
    for (int i = 0; i < 4; ++i) f.frame(c, {0, 0});
    s = c.status();
    EXPECT_EQ(s.step, 4);
    EXPECT_NE(s.last_error.find("left eye: the pupil was found in only 0 % of the frames"),
              std::string::npos)
        << s.last_error;
    const Vec2 looks[] = {{112, 80}, {88, 80}, {100, 73}, {100, 89}};
    for (const Vec2 at : looks) {
        eye(at, true, 66, 94);
        ASSERT_TRUE(c.apply(CalibrationAction::Pose).ok());
        for (int i = 0; i < 4; ++i) f.frame(c, {0, 0});
        EXPECT_TRUE(c.status().last_error.empty()) << c.status().last_error;
    }
    eye({100, 80}, false, 80, 82);  // closed: the pupil need not be seen
    ASSERT_TRUE(c.apply(CalibrationAction::Pose).ok());
    for (int i = 0; i < 4; ++i) f.frame(c, {0, 0});
    EXPECT_TRUE(c.status().last_error.empty()) << c.status().last_error;
    eye({100, 80}, true, 61, 94);  // wide
    ASSERT_TRUE(c.apply(CalibrationAction::Pose).ok());
    for (int i = 0; i < 4; ++i) f.frame(c, {0, 0});
    eye({100, 80}, true, 68, 89);  // squint
    ASSERT_TRUE(c.apply(CalibrationAction::Pose).ok());
    for (int i = 0; i < 4; ++i) f.frame(c, {0, 0});
    EXPECT_FALSE(c.active());
    const std::optional<Profile> p = c.takeProfile();
    ASSERT_TRUE(p.has_value());
    ASSERT_EQ(p->eyes.size(), 1U);
    EXPECT_EQ(p->eyes[0].rest.pupil.x, 100.0F);
    EXPECT_EQ(p->eyes[0].rest.found, 1.0F);
    EXPECT_EQ(p->eyes[0].steps[0].pupil.x, 112.0F);
    EXPECT_EQ(p->eyes[0].steps[3].pupil.y, 89.0F);
    EXPECT_EQ(p->eyes[0].steps[4].found, 0.0F);
    EXPECT_EQ(p->eyes[0].steps[4].upper_lid, 80.0F);
    EXPECT_EQ(p->eyes[0].steps[6].lower_lid, 89.0F);
    for (const std::string& w : p->quality.warnings) {
        EXPECT_EQ(w.find("eye"), std::string::npos) << "a clean eye calibration: " << w;
    }
}

}  // namespace
}  // namespace facebox
