// Synthetic eyes of the built-in synth: the per-frame eye state, the eye's geometry (where the
// pupil and the lids are for a state, shared by the renderer and the ground truth), a
// generator of natural eye behaviour, and the ARKit eye channels of a state.
//
// Sides are the actor's: Left is the actor's left eye, which a camera facing the actor sees on
// the picture's RIGHT (+x). Angles are radians: yaw > 0 turns an eye towards the picture's +x
// (the actor's left), pitch > 0 turns it up (the picture's -y). So eyeLookInLeft (the left eye
// turned toward the nose) is yaw < 0 on the left eye, eyeLookInRight is yaw > 0 on the right.
//
// The model (reference pixels of a 1280x720 frame, as render.cpp draws the face): an eyeball
// of radius 31 behind an almond-shaped opening 80 wide; the iris and the pupil are flat discs
// (radii 11.5 and 4.8) on the plane that cuts the ball at the limbus, so under the orthographic
// view their outlines are exact ellipses and the pupil's image centre is exactly the projection
// of the disc centre (the truth). The lids close over the ball: the upper lid down most of the
// way, the lower lid slightly up, meeting 3 px below the eye centre. The lids follow the gaze
// vertically (the upper lid by 0.45 of the pupil's vertical travel, the lower by 0.25), as real
// lids do; squint raises the lower lid, wide raises the upper lid.
#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "pipeline/types.hpp"

namespace facebox::synth {

enum class EyeSide : std::uint8_t { Left = 0, Right = 1 };

struct EyeState {
    float yaw = 0.0F;     // radians, > 0 toward the picture's +x
    float pitch = 0.0F;   // radians, > 0 up
    float blink = 0.0F;   // lid closure: 0 open, 1 closed
    float squint = 0.0F;  // 0..1
    float wide = 0.0F;    // 0..1
};

// Both eyes: [0] the actor's left (picture right), [1] the actor's right (picture left).
struct EyePair {
    std::array<EyeState, 2> eye{};
    [[nodiscard]] const EyeState& operator[](EyeSide s) const { return eye[static_cast<int>(s)]; }
    EyeState& operator[](EyeSide s) { return eye[static_cast<int>(s)]; }
};

// ARKit's 14 eye channels, in ARKit's (and Live Link Face's) order: eyeBlinkLeft,
// eyeLookDownLeft, eyeLookInLeft, eyeLookOutLeft, eyeLookUpLeft, eyeSquintLeft, eyeWideLeft,
// then the same seven for Right.
inline constexpr int kEyeChannelCount = 14;
extern const std::array<const char*, kEyeChannelCount> kEyeChannelNames;
// eyeLook* reach 1 at this angle (30 degrees) and are clamped beyond it.
inline constexpr float kLookFullScale = 0.5235988F;
std::array<float, kEyeChannelCount> eyeChannels(const EyePair& eyes);

// The state both synths hold during calibration eye step k (pipeline/eye_solver.hpp's EyeStep
// order: look left, right, up, down at the given angles in degrees, closed, wide, squint).
EyeState eyeStepTarget(int k, float side_deg, float up_deg, float down_deg);

// Geometry of one eye in reference pixels (1280x720 frame; render.cpp maps them to the frame).
struct EyeGeometry {
    Vec2 centre;               // centre of the eyeball's projection
    float ball = 31.0F;        // eyeball radius
    float iris = 11.5F;        // iris radius
    float pupil = 4.8F;        // pupil radius
    float half_width = 40.0F;  // centre to the corners
    float upper_open = 14.5F;  // upper lid above the centre, open, looking ahead
    float lower_open = 11.5F;  // lower lid below the centre
    float meet = 3.0F;         // where the lids meet when closed, below the centre
    float corner_drop = 1.0F;  // the corners sit this far below the centre
};
EyeGeometry eyeGeometry(EyeSide side);

// Where things are for a state, in the geometry's (reference) pixels.
struct EyeShape {
    Vec2 pupil;            // pupil (= iris) centre
    float upper_y = 0.0F;  // the upper lid's y on the eye's centre line (x = centre.x)
    float lower_y = 0.0F;  // the lower lid's y there (>= upper_y; equal when closed)
};
EyeShape eyeShape(const EyeGeometry& g, const EyeState& s);
// The lids' shape across the eye at x: 1 on the centre line, 0 at and beyond the corners.
float lidProfile(const EyeGeometry& g, float x);
// The upper and lower lid's y at x (the lids meet at the corners, |x - centre.x| >= half_width).
float upperLidAt(const EyeGeometry& g, const EyeShape& shape, float x);
float lowerLidAt(const EyeGeometry& g, const EyeShape& shape, float x);

// Where an eye is in a rendered frame, in frame pixels (pipeline/types.hpp convention).
struct EyeTruth {
    Vec2 pupil;              // the pupil's (and iris's) centre, covered by the lid or not
    float upper_lid = 0.0F;  // the lids' y in the pupil's column (the lid's edge)
    float lower_lid = 0.0F;
    float upper_lash = 0.0F;  // the top of the upper lid's lash line there
};
// The lash line's height above the upper lid's edge at the centre line, reference px.
inline constexpr float kLashHeight = 2.2F;

// A blink of the generated behaviour: frames [first, last] (inclusive) where the closure is
// above zero, and its largest closure at a frame.
struct BlinkEvent {
    int first = 0;
    int last = 0;
    float peak = 0.0F;
};

struct EyeTimeline {
    std::vector<EyePair> frames;
    std::vector<BlinkEvent> blinks;
};

// Natural eye behaviour for `frames` frames at `fps`, deterministic for a seed: blinks 15-20 a
// minute (intervals 1.0-5.7 s), 100-300 ms each, a quarter of them partial (closure 0.6-0.85);
// fixations of 0.15-1.2 s with a slow drift, saccades between them (main sequence: 21 ms +
// 2.2 ms per degree, minimum-jerk profile), slow pursuit a fifth of the time (5-20 deg/s);
// gaze within yaw +-25 degrees, pitch -22..+15; episodes of squint or wide every few seconds.
// Both eyes move together (no vergence); blinks are bilateral.
EyeTimeline generateEyeMotion(int frames, double fps, std::uint64_t seed);

}  // namespace facebox::synth
