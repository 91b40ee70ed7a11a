// Live calibration (SPEC section 4), one controller shared by the buttons and the HTTP API so
// the two never disagree.
//
// Sequence: REST captures the rest pose (the mean of `capture_frames` tracked frames) and
// moves to the first group; POSE captures the current group and moves to the next; after the
// last group, with a layout that has eyes, the seven eye steps (pipeline/eye_solver.hpp: look
// left, right, up, down, closed, wide, squint; each eye's observations are captured on the
// rest step and on these); then the profile is built (makeProfile, the eyes attached) and
// handed out once by takeProfile(). BACK
// (holding POSE 2 s) redoes the previous group; RESET (holding REST 3 s) abandons. While a
// capture runs, further actions are refused. A marker never tracked during a capture makes
// that capture fail with a message naming it; the step stays, so the actor can try again
// (an eye step fails the same way when a look step found a pupil in under a fifth of its
// frames).
//
// While calibrating, the weights sent out are not solved: the blendshapes of the group being
// trained are animated 0 -> 1 -> hold -> 0 in a loop, all others 0 (thesis 4.5), so the render
// PC shows the actor the pose to make; an eye step animates its eye channels the same way
// (looking left: eyeLookOutLeft and eyeLookInRight). The rest step shows all zeros.
//
// Threading: not thread-safe. The pipeline thread owns it; actions from buttons and HTTP
// reach it through the daemon's command queue and are applied between frames.
#pragma once

#include "firmware-app/daemon/command_result.hpp"

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "pipeline/calibration.hpp"
#include "pipeline/eye_solver.hpp"
#include "pipeline/layout.hpp"
#include "pipeline/pipeline.hpp"
#include "pipeline/profile.hpp"

namespace facebox {

enum class CalibrationAction { Rest, Pose, Back, Reset };

struct CalibrationStatus {
    bool active = false;        // a calibration is in progress
    bool capturing = false;     // frames are being averaged right now
    int step = 0;               // 0 = rest, 1..groups = group index + 1, then the eye steps
    int steps = 0;              // groups + 1 (+ 7 eye steps with eyes)
    std::string group;          // group to pose, or the eye step ("eyes_look_left"); "" on rest
    std::vector<std::string> blendshapes;  // what that group trains (the channels, for eyes)
    std::string instruction;    // for the status page and the log
    int captured_frames = 0;    // of capture_frames, during a capture
    std::string last_error;     // why the last capture or action failed
};

class CalibrationController {
public:
    CalibrationController(const Layout& layout, int capture_frames);

    // Applies an action; returns "" or the reason it was refused.
    CommandResult apply(CalibrationAction action);

    // Feeds one tracked frame. While calibrating, overwrites result.weights with the
    // animated pose (and marks result.solved false); returns true if it did.
    bool onFrame(FrameResult& result);

    // The finished profile, once, after the last group was captured.
    std::optional<Profile> takeProfile();

    [[nodiscard]] CalibrationStatus status() const;
    [[nodiscard]] bool active() const { return step_ >= 0; }
    // Cheap, allocation-free views for the daemon's per-frame status: revision() changes with
    // every change status() would show except the capture count, which capturedFrames() gives.
    [[nodiscard]] std::uint64_t revision() const { return revision_; }
    [[nodiscard]] int capturedFrames() const { return capturing_ ? accumulator_.frames() : 0; }
    [[nodiscard]] int step() const { return step_; }

    // Animation level 0..1 at time t (seconds since the step began): 0.8 s up, 0.6 s hold at 1,
    // 0.8 s down, 0.4 s at 0.
    static float animationLevel(double t);

private:
    void finishCapture();
    void finishProfile();
    [[nodiscard]] std::string instruction() const;
    // The eye step of step_ (0..6), or -1 on the rest and group steps.
    [[nodiscard]] int eyeStep() const;
    [[nodiscard]] int totalSteps() const;
    // Puts the current eye step's animated channels in result.eye_weights.
    void animateEyes(int eye_step, float level, FrameResult& result) const;

    const Layout& layout_;
    int capture_frames_;
    int step_ = -1;             // -1 idle; 0 rest; g + 1 = group g
    bool capturing_ = false;
    PoseAccumulator accumulator_;
    std::vector<Vec2> rest_;
    std::vector<char> rigid_;  // the layout's rigid markers: poses are captured without slip
    std::vector<std::vector<Vec2>> poses_;
    EyeAccumulator eye_accumulator_;
    std::vector<EyeProfile> eyes_;  // per Layout::eyes: what the rest and eye steps captured
    std::vector<Vec2> positions_;   // scratch: this frame's marker positions, for the slip
    std::vector<char> rigid_use_;
    std::optional<Profile> finished_;
    std::string last_error_;
    std::int64_t step_start_ns_ = -1;  // timestamp of the first frame of the current step
    std::uint64_t revision_ = 0;
};

}  // namespace facebox
