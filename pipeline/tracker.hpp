// Marker tracker (thesis appendix A, plus re-acquisition).
//
// Each marker predicts where it will be (none / velocity / acceleration from its last three
// positions), centres its own search window there, clipped at the frame edge, and takes the
// centre of mass of its colour's keyed weights inside the window as its new, sub-pixel
// position. With `iterations` > 1 the window is re-centred on that result and the centre of
// mass taken again, which removes the pull of a dot that was cut by the window edge.
// A window with less than `min_mass` keyed weight is empty: the marker keeps its last
// position and is flagged lost.
//
// Re-acquisition (beyond the thesis): a lost marker searches a window `reacquire_scale` times
// its own, centred where the rest layout says it should be given how the tracked markers have
// moved (their median offset from rest); blobs of its colour are found by connected
// components in the keyed image and the one nearest that expectation, not already claimed by
// a tracked neighbour of the same colour, becomes its new position.
//
// All buffers are sized at construction; track() allocates nothing.
#pragma once

#include <span>
#include <utility>
#include <vector>

#include "pipeline/chroma_key.hpp"
#include "pipeline/layout.hpp"
#include "pipeline/types.hpp"

namespace facebox {

struct MarkerObservation {
    Vec2 pos;          // tracked centre (held at the last good position while lost)
    float mass = 0.0F; // keyed mass of the final window
    bool lost = true;
};

class Tracker {
public:
    Tracker(const Layout& layout, const TrackingParams& params);

    // Start positions (the config's `at`, or a profile's rest pose) for all markers. Also the
    // reference layout that re-acquisition matches against.
    void reset(std::span<const Vec2> start);

    // Track one frame. out.size() == number of markers.
    void track(const FrameView& frame, std::span<MarkerObservation> out);

    [[nodiscard]] std::size_t markerCount() const { return markers_.size(); }
    // Frames each marker has been lost for (0 while tracked).
    [[nodiscard]] int lostFrames(std::size_t marker) const { return state_[marker].lost_frames; }
    [[nodiscard]] const ChromaKernels& kernels() const { return *kernels_; }
    // Use a specific kernel set (tests and benchmarks compare them).
    void setKernels(const ChromaKernels& kernels) { kernels_ = &kernels; }

private:
    struct State {
        Vec2 p0, p1, p2;   // last three positions, p0 newest
        int history = 0;   // how many of p0..p2 are valid
        int lost_frames = 0;
        bool tracked = false;
    };

    [[nodiscard]] Vec2 predict(const State& s) const;
    void dropMergedMarkers(std::span<MarkerObservation> out);
    void dropMarker(std::size_t m, std::span<MarkerObservation> out);
    // shift: median offset of the tracked markers from the reference (0 if none is tracked).
    bool reacquire(const FrameView& frame, std::size_t m, std::span<MarkerObservation> out,
                   Vec2 shift);

    std::vector<MarkerDef> markers_;
    TrackingParams params_;
    ChromaKey keys_[2];
    const ChromaKernels* kernels_;
    std::vector<State> state_;
    std::vector<Vec2> reference_;      // rest layout for re-acquisition
    // Scratch for re-acquisition, sized for the largest widened window.
    std::vector<float> scratch_weights_;
    std::vector<int> scratch_labels_;
    std::vector<int> scratch_stack_;
    std::vector<float> scratch_dx_, scratch_dy_;
    std::vector<char> scratch_bands_;  // re-acquisition: bands of rows that may hold blobs
    // The merge check: marker indices ordered by x (kept between frames, so re-sorting is
    // nearly free) and the candidate pairs it finds.
    std::vector<int> by_x_;
    std::vector<std::pair<int, int>> merge_pairs_;
};

}  // namespace facebox
