// RigSession: a synthetic session rendered from a real face rig, the generator behind
// `facebox synth --rig DIR`. Face Cap by Bannaflak (https://www.bannaflak.com/face-cap).
//
// Same shape as SynthSession (session.hpp), so `facebox synth` writes the same files: a
// calibration segment (rest, then each group of the layout: ramp up, hold, ramp down, the
// group's blendshapes at weight 1), then a performance, with ground truth per frame (weights,
// marker centres) and the hold ranges.
//
// Weights: the layout's blendshapes are ARKit names, and each drives the rig's morph target of
// that name (browDownLeft -> browDown_L); every layout blendshape must exist in the rig. A
// calibration pose that would hide dots seen at rest is held at less than 1 (see
// calibrationAmplitudes()). The
// performance drives the targets of the layout's blendshapes, or with all_targets all 52
// (blinks, mouthClose, ...: motion the layout has no blendshape for, as on a real face); the
// truth is the weight of each layout blendshape.
//
// Layout: the given layout's markers (names, colours, windows, regions) are painted on the
// rig's dots of the same names (rigDots()); the returned layout has every marker's `at` at its
// projected rest position and, for groups of several blendshapes, influences that split each
// marker's calibrated motion between them in proportion to the image motion each target gives
// it alone at weight 1 (the shipped layout's hand-written shares are for the built-in face).
//
// Eyes: the rig's mesh has no eyeballs (its eye openings are holes), so the renderer puts a
// sphere of 12 mm radius behind each opening (rig_render.hpp): the opening is the centroid of
// the lid margins (the mesh's open boundary among the vertices eyeBlink_L / _R move), the
// ball's centre 9.5 mm behind it (-z), so its front sits at the lid plane and the skin hides
// it around the opening and when the lids close. Per frame an eye state (synth::EyeState):
//  - the recorded performance drives the rig's 14 eye targets as recorded (the lids move as
//    the actor's did), and the gaze comes from the same weights: left yaw = (eyeLookOutLeft -
//    eyeLookInLeft) * 30 degrees, right yaw = (eyeLookInRight - eyeLookOutRight) * 30, pitch
//    = (eyeLookUp - eyeLookDown) * 30 per eye; blink, squint, wide = the weights. The eye
//    channels' truth is those weights (clamped 0..1): synth::eyeChannels() of the state gives
//    the same wherever In and Out (Up and Down) are not both above 0 (the recording has them
//    both at once for a few percent of its frames, by up to ~0.05: there the truth keeps both);
//  - generated performances (fast, speech) take synth::generateEyeMotion() and drive the eye
//    targets with synth::eyeChannels() of it;
//  - the calibration segment looks ahead with open eyes (rest and groups), then holds the
//    seven eye steps (pipeline/eye_solver.hpp order) like the groups, driving the eyeLook
//    targets at angle / 30 degrees during the looks so the lids follow.
// The returned layout's [[eye]] windows are centred on each opening's projection at rest
// (offset from the re-projected anchors) and cover 1.5 x its projected size, at least the
// given size.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "hal/synth/session.hpp"
#include "pipeline/layout.hpp"
#include "pipeline/types.hpp"

namespace facebox {

enum class RigPerformanceKind { Recorded, Fast, Speech };

struct RigSynthOptions {
    std::string rig_dir;
    int width = 1280;
    int height = 720;
    double fps = 60.0;
    std::uint64_t seed = 1;
    double noise_sigma = 3.0;
    // Camera: distance from the look-at point in front of the face (metres), pitch (degrees,
    // positive = camera above looking down), horizontal field of view (degrees).
    double distance_m = 0.27;
    double tilt_deg = 0.0;
    double hfov_deg = 70.0;
    double dot_diameter_mm = 3.5;
    RigPerformanceKind performance = RigPerformanceKind::Recorded;
    double speed = 1.0;  // performance time runs this much faster
    double performance_seconds =
        0.0;  // 0: the recording's length / speed (generated: 10 s / speed)
    // Recorded: the performance starts this far into the recording (seconds; it fades in from
    // the rest pose there as at 0).
    double performance_from_s = 0.0;
    int rest_frames = 40;
    int ramp_frames = 16;
    int hold_frames = 24;
    double exposure = 0.0;         // shutter open, in frame periods (0: no motion blur)
    int blur_samples = 5;          // renders averaged over the exposure
    double drift = 0.0;            // brightness drift amplitude (0.2 = +-20 %), slow
    double white_balance = 0.0;    // R/B gain shift amplitude (0.1: R +-10 %, B -+10 %), slow
    double gain = 1.0;             // constant exposure gain (0.6: a darker picture), under the drift
    std::array<double, 5> lens{};  // k1, k2, p1, p2, k3 (OpenCV pinhole), applied to projections
    double slip_px = 0.0;          // helmet slip amplitude: translation (px) ...
    double slip_deg = 0.0;         // ... and rotation (degrees), slow
    // false: the performance drives only the morph targets of the layout's blendshapes (the
    // others stay 0), so a perfect tracker leaves only the linear model's own error; true: all
    // 52 (blinks, mouthClose, mouthPress... that the layout cannot explain, as on a real face).
    bool all_targets = false;
    // Eyeballs and lashes rendered behind the openings (false: the holes; the eye targets and
    // the eye truth are the same either way).
    bool eyes = true;
    // With a layout that has [[eye]]s (and eyes): the seven eye steps after the groups, the
    // looks at these angles (config [eyes] look_side_deg, look_up_deg, look_down_deg).
    bool eye_calibration = true;
    float look_side_deg = 25.0F;
    float look_up_deg = 15.0F;
    float look_down_deg = 20.0F;
};

class RigSession {
  public:
    // Loads the rig (and performance.csv for Recorded); layout gives the markers, groups and
    // blendshapes. Throws facebox::Error on a bad rig, a marker without a dot, a blendshape the
    // rig lacks, or bad options.
    RigSession(const Layout& layout, const RigSynthOptions& options);
    ~RigSession();
    RigSession(const RigSession&) = delete;
    RigSession& operator=(const RigSession&) = delete;

    [[nodiscard]] const RigSynthOptions& options() const;
    [[nodiscard]] const SynthSchedule& schedule() const;
    [[nodiscard]] int frameCount() const;
    // The layout for this rig and camera (see above): what the written config holds.
    [[nodiscard]] const Layout& layout() const;
    // Pinhole intrinsics of the camera: fx = fy, cx, cy (pixels).
    [[nodiscard]] std::array<double, 3> intrinsics() const;
    // Rig vertex of each marker (layout order).
    [[nodiscard]] std::span<const int> dotVertices() const;
    // Per layout group, the weight its calibration pose holds: 1, or less for a pose that at 1
    // hides dots seen at rest (rolled lips); its blendshapes' truth is rig weight / amplitude.
    [[nodiscard]] std::span<const float> calibrationAmplitudes() const;

    // Cuts the performance so that the session has `total` frames (>= the calibration length).
    void truncate(int total);

    // Ground truth of frame i: layout blendshape weights and marker centres (slip and lens
    // included), at the middle of the exposure. A marker's centre is the projection of its
    // paint's 3-D centroid (the disc on the faceted mesh around the dot's vertex), within
    // ~1 px of the vertex's projection.
    void truth(int frame, std::span<float> weights, std::span<Vec2> markers) const;
    // The rig's 52 target weights of frame i (rig order).
    [[nodiscard]] std::span<const float> rigWeights(int frame) const;
    // Renders frame i as YUYV. visible (optional, one per marker): the dot is seen at the
    // middle of the exposure (not hidden by the lips, not turned away, inside the frame).
    void render(int frame, std::span<std::uint8_t> dst, std::span<std::uint8_t> visible = {});

    // The eyes of frame i (see above), the truth of ARKit's 14 eye channels (synth order,
    // kEyeChannelNames), and where the pupil is in the picture: the projection of the
    // ball's front along the gaze (slip and lens included). The lids: as rendered, the edges of
    // the run of eyeball pixels in the pupil's column (upper_lid = its top row - 0.5, lower_lid
    // = its bottom + 0.5, the lashes above upper_lid), known once frame i was rendered (NaN
    // before, and when no eyeball shows within 40 rows of the pupil: closed). upper_lash: NaN.
    [[nodiscard]] const synth::EyePair& eyes(int frame) const;
    [[nodiscard]] std::array<float, synth::kEyeChannelCount> eyeChannels(int frame) const;
    [[nodiscard]] synth::EyeTruth eyeTruth(int frame, synth::EyeSide side) const;
    // Blinks of the performance: recorded, the runs of frames where either eye's eyeBlink is
    // 0.5 or more (peak: the larger eye's); generated, the generator's blinks.
    [[nodiscard]] const std::vector<synth::BlinkEvent>& blinks() const;

    // Marker centres (as truth()) for rig-order weights through the camera at rest (no slip),
    // for tests.
    void project(std::span<const float> rig_weights, std::span<Vec2> markers) const;

  private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace facebox
