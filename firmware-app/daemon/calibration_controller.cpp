// Live calibration state machine (see calibration_controller.hpp).
#include "firmware-app/daemon/calibration_controller.hpp"

#include <algorithm>
#include <cmath>

#include "pipeline/error.hpp"

namespace facebox {

namespace {

CommandResult refused(const char* why) { return CommandResult::failed(CommandError::Refused, why); }

}  // namespace

CalibrationController::CalibrationController(const Layout& layout, int capture_frames)
    : layout_(layout),
      capture_frames_(std::max(1, capture_frames)),
      accumulator_(layout.markers.size()),
      rigid_(rigidMarkers(layout)),
      poses_(layout.groups.size()),
      eye_accumulator_(layout.eyes.size(), static_cast<std::size_t>(capture_frames_)),
      eyes_(layout.eyes.size()),
      positions_(layout.markers.size()),
      rigid_use_(layout.markers.size()) {
    for (std::size_t e = 0; e < layout.eyes.size(); ++e) eyes_[e].side = layout.eyes[e].side;
}

int CalibrationController::totalSteps() const {
    return static_cast<int>(layout_.groups.size()) + 1 + (layout_.eyes.empty() ? 0 : kEyeStepCount);
}

int CalibrationController::eyeStep() const {
    const int k = step_ - static_cast<int>(layout_.groups.size()) - 1;
    return k >= 0 && k < kEyeStepCount && !layout_.eyes.empty() ? k : -1;
}

namespace {

// The channel an eye step trains on an eye of `side`.
int stepChannel(int eye_step, EyeSide side) {
    const bool left = side == EyeSide::Left;
    switch (static_cast<EyeStep>(eye_step)) {
        case EyeStep::LookLeft:  // toward the actor's left: out for the left eye
            return left ? LookOut : LookIn;
        case EyeStep::LookRight:
            return left ? LookIn : LookOut;
        case EyeStep::LookUp:
            return LookUp;
        case EyeStep::LookDown:
            return LookDown;
        case EyeStep::Closed:
            return Blink;
        case EyeStep::Wide:
            return Wide;
        case EyeStep::Squint:
            break;
    }
    return Squint;
}

}  // namespace

void CalibrationController::animateEyes(int eye_step, float level, FrameResult& result) const {
    for (std::size_t e = 0; e < layout_.eyes.size(); ++e) {
        const std::size_t at = e * kEyeChannelsPerEye +
                               static_cast<std::size_t>(stepChannel(eye_step, layout_.eyes[e].side));
        if (at < result.eye_weights.size()) result.eye_weights[at] = level;
    }
}

CommandResult CalibrationController::apply(CalibrationAction action) {
    ++revision_;  // a refusal changes last_error in status() too
    if (capturing_ && action != CalibrationAction::Reset) {
        return refused("a pose is being captured; wait for it to finish");
    }
    switch (action) {
        case CalibrationAction::Rest:
            // REST starts (or restarts) the sequence at the rest pose.
            step_ = 0;
            finished_.reset();
            break;
        case CalibrationAction::Pose:
            if (step_ < 1 || step_ >= totalSteps()) {
                return refused(step_ < 0 ? "not calibrating: press REST first (relaxed face)"
                                         : "the rest pose comes first: press REST");
            }
            break;
        case CalibrationAction::Back:
            if (step_ < 1) return refused("nothing to go back to");
            step_ = std::max(1, step_ - 1);  // redo the previous group (or the first)
            step_start_ns_ = -1;
            last_error_.clear();
            return CommandResult::done();
        case CalibrationAction::Reset:
            step_ = -1;
            capturing_ = false;
            accumulator_.reset();
            last_error_.clear();
            return CommandResult::done();
    }
    capturing_ = true;
    accumulator_.reset();
    eye_accumulator_.reset();
    last_error_.clear();
    return CommandResult::done();
}

float CalibrationController::animationLevel(double t) {
    constexpr double kUp = 0.8, kHold = 0.6, kDown = 0.8, kRest = 0.4;
    const double phase = std::fmod(std::max(t, 0.0), kUp + kHold + kDown + kRest);
    if (phase < kUp) return static_cast<float>(phase / kUp);
    if (phase < kUp + kHold) return 1.0F;
    if (phase < kUp + kHold + kDown) return static_cast<float>(1.0 - (phase - kUp - kHold) / kDown);
    return 0.0F;
}

bool CalibrationController::onFrame(FrameResult& result) {
    if (step_ < 0) return false;
    if (capturing_) {
        // Profile space (undistorted with a lens); a pose without the helmet's slip since
        // the rest pose, measured on the rigid markers.
        const int eye_step = eyeStep();
        if (eye_step >= 0) {
            // The eyes, without the slip since the rest pose (the identity with nothing rigid).
            for (std::size_t m = 0; m < positions_.size(); ++m) {
                positions_[m] = result.undistorted[m].pos;
                rigid_use_[m] = rigid_[m] != 0 && !result.undistorted[m].lost ? 1 : 0;
            }
            eye_accumulator_.add(result.eyes, estimateSimilarity(rest_, positions_, rigid_use_));
            accumulator_.add(result.undistorted);  // counts the frames
        } else if (step_ >= 1) {
            accumulator_.addWithoutSlip(result.undistorted, rest_, rigid_);
        } else {
            accumulator_.add(result.undistorted);
            eye_accumulator_.add(result.eyes, Similarity{});
        }
        if (accumulator_.frames() >= capture_frames_) finishCapture();
    }
    if (step_ < 0) return false;  // the last capture finished the calibration
    if (step_start_ns_ < 0) step_start_ns_ = result.timestamp_ns;
    std::fill(result.weights.begin(), result.weights.end(), 0.0F);
    std::fill(result.eye_weights.begin(), result.eye_weights.end(), 0.0F);
    std::fill(result.eye_angles.begin(), result.eye_angles.end(), 0.0F);
    if (step_ >= 1) {
        const float level =
            animationLevel(static_cast<double>(result.timestamp_ns - step_start_ns_) * 1e-9);
        for (std::size_t j = 0; j < layout_.blendshapes.size(); ++j) {
            if (layout_.blendshapes[j].group == step_ - 1) result.weights[j] = level;
        }
        if (eyeStep() >= 0) animateEyes(eyeStep(), level, result);
    }
    result.solved = false;
    return true;
}

void CalibrationController::finishCapture() {
    ++revision_;
    capturing_ = false;
    const int eye_step = eyeStep();
    if (eye_step >= 0) {
        const auto step = static_cast<EyeStep>(eye_step);
        const bool look = eye_step <= static_cast<int>(EyeStep::LookDown);
        for (std::size_t e = 0; e < eyes_.size(); ++e) {
            const EyeSample s = eye_accumulator_.sample(e);
            if (look && s.found < 0.2F) {
                last_error_ = std::string(eyeSideName(eyes_[e].side)) +
                              " eye: the pupil was found in only " +
                              std::to_string(static_cast<int>(100.0F * s.found)) +
                              " % of the frames; look at the mark with the eyes open and try again";
                return;
            }
        }
        for (std::size_t e = 0; e < eyes_.size(); ++e) {
            eyes_[e].steps[static_cast<std::size_t>(step)] = eye_accumulator_.sample(e);
        }
        ++step_;
        step_start_ns_ = -1;
        if (step_ < totalSteps()) return;
        finishProfile();
        return;
    }
    const int region = step_ == 0 ? -1 : layout_.groups[step_ - 1].region;
    for (std::size_t m = 0; m < layout_.markers.size(); ++m) {
        // A group's pose needs its own region's markers; the rest pose needs them all.
        if (region >= 0 && layout_.markers[m].region != region) continue;
        if (accumulator_.tracked(m) == 0) {
            last_error_ = "marker \"" + layout_.markers[m].name +
                          "\" was not found in any captured frame; check the dot and try again";
            return;
        }
    }
    const std::vector<Vec2> mean = accumulator_.mean();
    if (step_ == 0) {
        rest_ = mean;
        for (std::size_t e = 0; e < eyes_.size(); ++e) {
            eyes_[e] = EyeProfile{};
            eyes_[e].side = layout_.eyes[e].side;
            eyes_[e].rest = eye_accumulator_.sample(e);
        }
    } else {
        poses_[step_ - 1] = mean;
    }
    ++step_;
    step_start_ns_ = -1;
    if (step_ < totalSteps()) return;
    finishProfile();
}

void CalibrationController::finishProfile() {
    try {
        finished_ = makeProfile(layout_, rest_, poses_);
        attachEyes(*finished_, layout_, eyes_);
    } catch (const Error& e) {
        last_error_ = e.what();
    }
    step_ = -1;
}

std::optional<Profile> CalibrationController::takeProfile() {
    std::optional<Profile> p;
    p.swap(finished_);
    return p;
}

std::string CalibrationController::instruction() const {
    if (step_ < 0) return "press REST with a relaxed face to start calibrating";
    if (capturing_) return "hold still: capturing";
    if (step_ == 0) return "relax your face, eyes open looking ahead, and press REST";
    if (eyeStep() >= 0) {
        return std::string(eyeStepInstruction(static_cast<EyeStep>(eyeStep()))) +
               " and press POSE (hold POSE 2 s to redo the previous step, REST 3 s to abandon)";
    }
    return "make the pose \"" + layout_.groups[step_ - 1].name +
           "\" and press POSE (hold POSE 2 s to redo the previous one, REST 3 s to abandon)";
}

CalibrationStatus CalibrationController::status() const {
    CalibrationStatus s;
    s.active = step_ >= 0;
    s.capturing = capturing_;
    s.step = std::max(step_, 0);
    s.steps = totalSteps();
    if (eyeStep() >= 0) {
        s.group = eyeStepName(static_cast<EyeStep>(eyeStep()));
        for (const EyeDef& e : layout_.eyes) {
            s.blendshapes.push_back(eyeChannelName(e.side, stepChannel(eyeStep(), e.side)));
        }
    } else if (step_ >= 1) {
        s.group = layout_.groups[step_ - 1].name;
        for (const BlendshapeDef& b : layout_.blendshapes) {
            if (b.group == step_ - 1) s.blendshapes.push_back(b.name);
        }
    }
    s.instruction = instruction();
    s.captured_frames = capturing_ ? accumulator_.frames() : 0;
    s.last_error = last_error_;
    return s;
}

}  // namespace facebox
