// From eye measurements (pipeline/eyes.hpp) to ARKit's eye channels and the eyes' angles,
// through a per-actor eye calibration; and that calibration's capture.
//
// Channels, seven per eye in ARKit's (and Live Link Face's) order: eyeBlink, eyeLookDown,
// eyeLookIn, eyeLookOut, eyeLookUp, eyeSquint, eyeWide, each with the eye's side ("Left" is
// the actor's left, the picture's right). Angles, radians: yaw > 0 turns the eye toward the
// actor's left (the picture's +x), pitch > 0 up. eyeLookIn of the left eye is yaw < 0 (toward
// the nose), of the right eye yaw > 0; eyeLookUp/Down from pitch; all four reach 1 at
// EyeParams::look_full_deg and are clamped there.
//
// Calibration: the rest pose (eyes open, looking ahead) and seven eye steps, captured like
// the groups (the median of each eye's observations over the captured frames):
//   eyes_look_left / _right  the actor looks at a mark look_side_deg to their left / right
//   eyes_look_up / _down     at a mark look_up_deg above / look_down_deg below straight ahead
//   eyes_closed              eyes gently closed (eyeBlink 1)
//   eyes_wide                eyes wide open (eyeWide 1)
//   eyes_squint              a squint (eyeSquint 1: the lower lids raised)
// "As far as comfortable" instead of marks works too; then the angles are the config's guess.
//
// The map (EyeMap): positions are taken against the rest pose as the camera saw it, with the
// helmet's slip (pipeline/slip.hpp, from rigid markers) undone: a helmet camera does not move
// against the head, so no expression (a brow raise moving the eye window's anchors) reads as
// gaze. Gaze: the pupil's offset from its rest position is written in the two captured
// directions of its quadrant (left or right, up or down): offset = a * (look_left - rest) +
// b * (look_up - rest), say; a and b are the sines of the angles as fractions of the marks'
// (an eyeball turning about its centre moves the pupil's image by sin(angle)), the yaw's sine
// divided by cos(pitch). So a camera that sees the eye from below or tilted is calibrated
// out, and nasal and temporal, up and down each get their own scale. Lids: the open lids
// follow the gaze vertically (as real lids do); their positions at rest, up and down give a
// line per lid. Their displacement from that line, (du, dl), is split into the closed, wide
// and squint steps' displacements, non-negative: closing moves the upper lid down, wide moves
// it up, squint moves the lower lid up. Closing is taken toward where the closed step's lids
// met, from where this gaze holds them open (the lids meet in the same place wherever the
// eye looked before the blink). A closed eye (the pupil not found) holds its gaze.
// A pupil found further out than twice the marks' angles (a brow or a shadow taken for it)
// leaves the gaze where it was. Without the eye steps (a profile made from the rest pose alone)
// a typical eye is assumed
// (gaze 2 iris radii per radian, lids closing to a tenth of the rest aperture).
//
// All of it is allocation-free per frame once constructed.
#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "pipeline/eyes.hpp"
#include "pipeline/layout.hpp"
#include "pipeline/profile.hpp"
#include "pipeline/slip.hpp"
#include "pipeline/smoothing.hpp"
#include "pipeline/types.hpp"

namespace facebox {

inline constexpr int kEyeChannelsPerEye = 7;
inline constexpr int kEyeAnglesPerEye = 2;  // yaw, pitch
// ARKit's stems, in its order; eyeChannelName() appends the side.
inline constexpr std::array<const char*, kEyeChannelsPerEye> kEyeChannelStems = {
    "eyeBlink", "eyeLookDown", "eyeLookIn", "eyeLookOut", "eyeLookUp", "eyeSquint", "eyeWide"};
enum EyeChannel : int { Blink = 0, LookDown, LookIn, LookOut, LookUp, Squint, Wide };
std::string eyeChannelName(EyeSide side, int channel);  // "eyeBlinkLeft"
std::string eyeAngleName(EyeSide side, int angle);      // "leftEyeYaw", "leftEyePitch"
const char* eyeSideName(EyeSide side);                  // "left", "right"

enum class EyeStep : std::uint8_t { LookLeft, LookRight, LookUp, LookDown, Closed, Wide, Squint };
const char* eyeStepName(EyeStep step);         // "eyes_look_left"
const char* eyeStepInstruction(EyeStep step);  // what the actor is asked to do
int eyeStepIndex(const std::string& name);     // -1 if not an eye step's name

struct EyeParams {
    // The calibration marks' angles from straight ahead, degrees.
    float look_side_deg = 25.0F;
    float look_up_deg = 15.0F;
    float look_down_deg = 20.0F;
    // eyeLook* reach 1 here (ARKit's channels saturate around it), degrees.
    float look_full_deg = 30.0F;
    // One Euro on the gaze angles (degrees in, per second); blink, squint and wide are not
    // smoothed: a blink is 3-10 frames, a filter would take its bottom off.
    bool smoothing = true;
    double min_cutoff_hz = 2.0;
    double beta = 1.0;  // cutoff increase per degree per second: a saccade passes unsmoothed
    double d_cutoff_hz = 1.0;
};

// Collects the observations of one capture for every eye, then reduces them to EyeSamples.
// Storage is reserved for `capacity` frames; more may be added (offline, allocating).
class EyeAccumulator {
  public:
    EyeAccumulator(std::size_t eyes, std::size_t capacity);
    void reset();
    // One frame's observations (Layout::eyes order), with the slip since the rest pose
    // undone (identity: as measured).
    void add(std::span<const EyeObservation> eyes, const Similarity& slip);
    [[nodiscard]] int frames() const { return frames_; }
    [[nodiscard]] EyeSample sample(std::size_t eye) const;

  private:
    struct Row {
        Vec2 pupil;
        float upper = 0, lower = 0, iris = 0;
        bool found = false;
    };
    std::size_t eyes_;
    int frames_ = 0;
    std::vector<std::vector<Row>> rows_;  // [eye][frame]
};

// The findings an actor should see (a pupil not found in many frames of a step, a look that
// hardly moved the pupil, closed lids that did not close).
std::vector<std::string> assessEyes(const Layout& layout, std::span<const EyeProfile> eyes);

// Gives a profile its eyes (one per Layout::eyes) and their findings among its warnings.
void attachEyes(Profile& profile, const Layout& layout, std::vector<EyeProfile> eyes);

// What the map derives from one EyeProfile (public for tests).
struct EyeMap {
    EyeSide side = EyeSide::Left;
    Vec2 rest;                         // the rest pupil
    std::array<Vec2, 4> dir{};         // pupil offset at look left, right, up, down
    std::array<float, 4> sines{};      // the sine of each of those marks' angles (signed)
    float upper0 = 0, lower0 = 0;      // the lids at rest
    float upper_slope = 0, lower_slope = 0;  // lid y per px of the pupil's vertical offset
    Vec2 closed;                       // the closed lids' y (upper, lower): where they meet
                                       // does not depend on where the eye looked
    Vec2 wide, squint;                 // lid displacements (du, dl) of those steps
    bool gaze_calibrated = false;      // the four look steps were captured
};
EyeMap makeEyeMap(const EyeProfile& profile, const EyeParams& params);

class EyeSolver {
  public:
    EyeSolver(const Layout& layout, const EyeParams& params);
    // Installs the calibration of every Layout::eyes entry (empty: none, the outputs stay 0).
    void setProfile(std::span<const EyeProfile> eyes);
    [[nodiscard]] bool calibrated() const { return !maps_.empty(); }
    void reset();
    // channels: kEyeChannelsPerEye per eye, angles: kEyeAnglesPerEye per eye (Layout::eyes
    // order). `slip`: the helmet's slip this frame (identity without rigid markers).
    void solve(std::span<const EyeObservation> eyes, const Similarity& slip,
               std::int64_t timestamp_ns, std::span<float> channels, std::span<float> angles);

  private:
    EyeParams params_;
    std::size_t count_;
    std::vector<EyeSide> sides_;
    std::vector<EyeMap> maps_;
    std::vector<Vec2> gaze_;      // per eye: (yaw, pitch) degrees, held while closed
    std::vector<Vec2> smoothed_;  // the same smoothed
    OneEuro filter_;
};

}  // namespace facebox
