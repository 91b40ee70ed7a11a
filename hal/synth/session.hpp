// Synthetic helmet-camera sessions with ground truth: the generator behind `facebox synth`
// and the `demo:` camera.
//
// A session renders the layout's markers as anti-aliased blue and green dots of realistic
// size on a skin-toned, shaded face with sensor noise and slight camera shake, as YUYV
// (BT.601 limited range). Its timeline has a calibration segment (rest, then each group in
// layout order: ramp up, hold, ramp down) whose hold ranges are written out, then a
// performance segment of smooth random blendshape activity with speech-like ~3 Hz jaw motion.
//
// The eyes move (hal/synth/eyes.hpp: blinks, saccades, pursuit, fixations, squint and wide)
// over the whole timeline; their truth (state, ARKit channels, pupil and lids in the image) is
// apart from the markers', so the face model and the dots are the same with or without them.
//
// Ground truth per frame: every blendshape weight and every marker's true centre in the image
// (shake included). The face model is linear in the weights (marker = rest + sum_j w_j D_j,
// with D_j = the group's displacement field times the blendshape's influence), so a correct
// tracker + calibration + solver can recover the weights up to noise.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "hal/synth/eyes.hpp"
#include "pipeline/layout.hpp"
#include "pipeline/types.hpp"

namespace facebox {

struct SynthOptions {
    int width = 1280;
    int height = 720;
    double fps = 30.0;
    std::uint64_t seed = 1;
    double noise_sigma = 3.0;       // Gaussian noise on every YUYV byte, 8-bit units
    double shake_px = 0.3;          // camera shake amplitude, pixels
    double dot_radius_px = 5.0;     // painted dot radius at 1280x720 (scaled with width)
    int performance_frames = 600;   // length of the performance segment
    // Calibration segment timing, frames: per pose ramp up, hold, ramp down; rest hold.
    int rest_frames = 30;
    int ramp_frames = 10;
    int hold_frames = 20;
    bool eye_motion = true;      // false: the eyes stay open, looking ahead
    bool eye_highlight = true;   // the corneal reflection of the helmet light
    // With a layout that has [[eye]]s, the calibration segment ends with the seven eye steps
    // (pipeline/eye_solver.hpp order: look left, right, up, down at these angles, closed, wide,
    // squint; ramp, hold, ramp each), and the rest hold looks straight ahead.
    bool eye_calibration = true;
    float look_side_deg = 25.0F;
    float look_up_deg = 15.0F;
    float look_down_deg = 20.0F;
};

struct FrameRange {
    int first = 0;  // inclusive
    int last = 0;   // inclusive
};

// A hold of frames [first, first + n - 1], trimmed at both ends when it is long enough (its
// first frames are still settling): what the calibration averages. Both synths schedule with it.
FrameRange holdRange(int first, int n);

struct SynthSchedule {
    FrameRange rest;                 // frames to average for the rest pose
    std::vector<FrameRange> groups;  // per layout group: frames of the held pose
    std::vector<FrameRange> eye_steps;  // per eye step (EyeStep order), or none
    int performance_start = 0;       // first frame of the performance segment
    int total_frames = 0;
};

class SynthSession {
public:
    SynthSession(const Layout& layout, const SynthOptions& options);
    ~SynthSession();
    SynthSession(const SynthSession&) = delete;
    SynthSession& operator=(const SynthSession&) = delete;

    [[nodiscard]] const SynthSchedule& schedule() const;
    [[nodiscard]] const SynthOptions& options() const;
    [[nodiscard]] int frameCount() const;

    // Length of the calibration segment (rest, every group, the eye steps) for a layout and options:
    // the first performance frame. Does not render anything.
    [[nodiscard]] static int calibrationLength(const Layout& layout, const SynthOptions& options);

    // Ground truth of frame i (0 <= i < frameCount()): weights per blendshape (layout order)
    // and marker centres (layout order), shake included.
    void truth(int frame, std::span<float> weights, std::span<Vec2> markers) const;

    // The eyes of frame i: their state (angles, closure, squint, wide) and where the renderer
    // put each pupil and lid (frame pixels). The ARKit channels: synth::eyeChannels(eyes(i)).
    [[nodiscard]] const synth::EyePair& eyes(int frame) const;
    [[nodiscard]] synth::EyeTruth eyeTruth(int frame, synth::EyeSide side) const;
    // The same for any state, and the box an eye's pixels lie in (frame pixels).
    [[nodiscard]] synth::EyeTruth eyeTruthOf(synth::EyeSide side, const synth::EyeState& state) const;
    [[nodiscard]] Rect eyeBox(synth::EyeSide side) const;
    // The blinks of the timeline (frames with closure > 0, peak closure), in order.
    [[nodiscard]] const std::vector<synth::BlinkEvent>& blinks() const;

    // Renders frame i as YUYV into dst (width * height * 2 bytes). Deterministic for a seed.
    void render(int frame, std::span<std::uint8_t> dst);

    // Renders arbitrary marker centres (for tests that need poses the timeline lacks).
    // The eyes are open, looking ahead, unless given.
    void renderMarkers(std::span<const Vec2> centres, int noise_frame, std::span<std::uint8_t> dst);
    void renderMarkers(std::span<const Vec2> centres, const synth::EyePair& eyes, int noise_frame,
                       std::span<std::uint8_t> dst);

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace facebox
