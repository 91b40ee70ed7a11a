// The per-frame pipeline in SPEC order: chroma key + tracking -> smoothing -> solve, and the
// eyes (pipeline/eyes.hpp) measured in windows that follow their anchor markers.
// One instance per camera; process() is the hot path: it allocates nothing and touches only
// the pixels inside the search windows. Without a profile it tracks and smooths only.
// With a lens (pipeline/lens.hpp) the tracker works in image space and its centres are
// undistorted right after tracking: smoothing, slip, calibration and the solve see undistorted
// points, and the model's predictions are distorted back before they place search windows.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "pipeline/eye_solver.hpp"
#include "pipeline/eyes.hpp"
#include "pipeline/layout.hpp"
#include "pipeline/lens.hpp"
#include "pipeline/profile.hpp"
#include "pipeline/slip.hpp"
#include "pipeline/smoothing.hpp"
#include "pipeline/solver.hpp"
#include "pipeline/timecode.hpp"
#include "pipeline/tracker.hpp"

namespace facebox {

struct PipelineParams {
    TrackingParams tracking;
    SmoothingParams smoothing;
    SolverParams solver;
    EyeParams eyes;
};

// Everything one frame produced. Sized once by Pipeline::makeResult() and reused.
struct FrameResult {
    std::uint64_t frame = 0;              // source sequence number
    std::int64_t timestamp_ns = 0;        // capture timestamp
    // The capture timestamp's timecode ([timecode], firmware-app/daemon/timecode_clock.hpp),
    // stamped by the daemon's pipeline loop; zero (00:00:00:00) offline.
    Timecode timecode;
    std::vector<MarkerObservation> markers;  // tracked, unsmoothed, image space (the picture's)
    // The same observations undistorted (profile space: what calibration averages and the
    // smoother takes); a copy of `markers` without a lens.
    std::vector<MarkerObservation> undistorted;
    std::vector<Vec2> smoothed;           // undistorted
    std::vector<float> weights;           // [0, 1], layout order; zeros without a profile
    std::vector<float> residuals;         // per region, RMS px; zeros without a profile
    int lost = 0;                         // markers lost this frame
    bool solved = false;                  // weights come from a solve
    // Helmet slip against the profile's rest pose, from the rigid markers (identity, markers
    // = 0, without a profile or rigid markers); removed from every marker before the solve.
    Similarity slip;
    // One per Layout::eyes, in its order: measured after tracking, in image space (the
    // picture's). An eye none of whose anchors is tracked is not measured: found false,
    // confidence 0, the pupil and lids of the last frame it was.
    std::vector<EyeObservation> eyes;
    // The eye channels (pipeline/eye_solver.hpp): kEyeChannelsPerEye per Layout::eyes entry
    // (eyeBlink, eyeLookDown, eyeLookIn, eyeLookOut, eyeLookUp, eyeSquint, eyeWide), and each
    // eye's yaw and pitch in radians; zeros without a profile that calibrated the eyes.
    std::vector<float> eye_weights;
    std::vector<float> eye_angles;
    // Time spent per stage, nanoseconds (steady clock), filled by process(); eyes_ns is the
    // eye measurement, between tracking and smoothing, and the eye channels after the solve
    // (in none of the others).
    std::int64_t track_ns = 0, smooth_ns = 0, solve_ns = 0, eyes_ns = 0;
};

// A result with every vector sized for `layout` (what a consumer's queue is filled with): the
// layout alone decides the sizes, no Pipeline needed.
FrameResult makeFrameResult(const Layout& layout);

// Everything an output sends per frame, in one index space: the layout's blendshapes (the
// weights), then the eye channels of each Layout::eyes entry ("eyeBlinkLeft", ...).
std::vector<std::string> outputChannelNames(const Layout& layout);
// Channel i of that list in a frame (0 past the end).
inline float channelValue(const FrameResult& r, std::size_t i) {
    if (i < r.weights.size()) return r.weights[i];
    i -= r.weights.size();
    return i < r.eye_weights.size() ? r.eye_weights[i] : 0.0F;
}

class Pipeline {
public:
    // `lens`: the camera's lens correction, or nullptr for none; not owned, it must outlive
    // the pipeline (the caller owns it, one per camera like the pipeline).
    Pipeline(const Layout& layout, const PipelineParams& params, Lens* lens = nullptr);

    [[nodiscard]] FrameResult makeResult() const;

    // Install a calibration (nullptr: none). Re-seeds the tracker from the profile's rest pose
    // if `reseed` (used at start-up; live calibration keeps tracking where it is).
    void setProfile(std::shared_ptr<const Profile> profile, bool reseed);
    [[nodiscard]] const std::shared_ptr<const Profile>& profile() const { return profile_; }

    // Restart tracking from the nominal layout (or the profile's rest pose) and clear filters.
    void reset();

    void process(const FrameView& frame, FrameResult& out);

    [[nodiscard]] const Layout& layout() const { return layout_; }
    [[nodiscard]] Tracker& tracker() { return tracker_; }
    [[nodiscard]] const Lens* lens() const { return lens_; }

private:
    // positions_ (image space) -> positions_ in profile space: undistorted with a lens.
    void toProfileSpace();
    // residual_ from where recovery left the markers against the model's predictions.
    void updateResiduals(std::span<const Vec2> model, std::span<const MarkerObservation> markers);
    // out.eyes from this frame's tracked markers (image space).
    void measureEyes(const FrameView& frame, FrameResult& out);

    Layout layout_;
    PipelineParams params_;
    Tracker tracker_;
    Lens* lens_ = nullptr;
    Smoother smoother_;
    std::shared_ptr<const Profile> profile_;
    std::optional<BlendshapeSolver> solver_;
    std::vector<Vec2> positions_;  // tracked positions, scratch for the smoother
    std::vector<Vec2> predicted_;  // the model's marker positions this frame (recovery)
    std::vector<Vec2> scratch_;    // lens scratch: undistorted positions, distorted predictions
    std::vector<Vec2> residual_;   // each marker's last seen offset from the model (picture)
    std::vector<Vec2> corrected_;  // the model's predictions plus those offsets (recovery)
    std::vector<MarkerObservation> trusted_;  // the markers the prediction is solved with
    std::vector<char> rigid_use_;             // rigid and tracked this frame
    std::vector<Vec2> stabilised_;            // smoothed positions with the slip removed
    std::vector<EyeMeasurer> eye_measurers_;  // one per Layout::eyes
    WarmRows eye_rows_;                       // the rows the eyes will read, read first
    std::uint32_t warm_sum_ = 0;
    EyeSolver eye_solver_;
    std::vector<EyeObservation> last_eyes_;   // each eye's last measured observation
    bool has_rigid_ = false;
    Similarity last_slip_{};  // the previous frame's, for the model's predictions
};

}  // namespace facebox
