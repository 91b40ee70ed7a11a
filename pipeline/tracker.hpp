// Marker tracker (thesis appendix A, plus re-acquisition).
//
// Each marker predicts where it will be (none / velocity / acceleration from its last three
// positions), centres its own search window there, clipped at the frame edge, and takes the
// centre of mass of its colour's keyed weights inside the window as its new, sub-pixel
// position. With `iterations` > 1 the window is re-centred on that result and the centre of
// mass taken again, which removes the pull of a dot that was cut by the window edge.
// A window with less than `min_mass` keyed weight is empty: the marker keeps its last
// position and is flagged lost; so is a centre of mass that falls in the gap between two
// dots (adaptive windows: the dot-sized window there holds nothing).
//
// Re-acquisition (beyond the thesis), recover(): a lost marker searches a window
// `reacquire_scale` times its own, centred where it should be. With a calibrated model (the
// pipeline's profile) that is the model's prediction: the frame is first solved with the
// markers that were tracked, and every marker predicted as rest + sum of w_k * b_k of its
// region, so a lower-lip dot lost in a fast jaw drop is looked for where the jaw and chin say
// it is. Tracked markers whose motion prediction was further from the model's than their own
// window (the dot may have left the window, and the window caught the wrong dot or a part of
// one) search around the model's prediction as well, and so do contested or untrusted ones
// more than 3 dot radii from it. (The pipeline adds to each prediction the marker's offset
// from the model when last seen: Pipeline::updateResiduals.) Without a model, a lost marker expects
// the offset from rest of the nearest tracked markers of its own region (the global median
// shift when none of them is tracked): a jaw that drops moves the chin, not the brows.
// The blobs of its colour inside its window are found by connected components in the keyed
// image; blobs a tracked marker of the colour sits on are not candidates. Candidates are then
// assigned one to one to the markers that want them, by the assignment of least total squared
// distance to their expectations (two lost neighbours never swap or share a dot), gated by
// each marker's own search window.
//
// All buffers are sized at construction; track() allocates nothing.
#pragma once

#include <array>
#include <cstdint>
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

    // Track one frame without a model: follow(), then recover(frame, {}, out).
    // out.size() == number of markers.
    void track(const FrameView& frame, std::span<MarkerObservation> out);

    // Pass 1: markers tracked last frame follow their motion prediction; of two markers of one
    // colour on one dot, the one farther from its reference is dropped (lost).
    void follow(const FrameView& frame, std::span<MarkerObservation> out);

    // Pass 2: lost markers (and, with a model, tracked markers whose motion prediction and
    // model prediction disagree by more than their window) search around where they should be;
    // candidates are assigned one to one. `model`: one predicted position per marker from the
    // calibrated model, or empty for none; a non-finite entry means no prediction for that
    // marker (its region had no tracked marker).
    void recover(const FrameView& frame, std::span<const Vec2> model,
                 std::span<MarkerObservation> out);

    [[nodiscard]] std::size_t markerCount() const { return markers_.size(); }
    // Frames each marker has been lost for (0 while tracked).
    [[nodiscard]] int lostFrames(std::size_t marker) const { return state_[marker].lost_frames; }
    // Whether follow() found the marker close to its motion prediction (within a quarter of
    // its window), and, with the acceleration predictor, to the prediction without that term:
    // a centroid that ran to the window's edge, or followed an overshoot, may be a neighbour's
    // dot or part of one, and the model prediction is solved without it.
    [[nodiscard]] bool trusted(std::size_t marker, const MarkerObservation& o) const;
    // Whether follow() left the marker, tracked, close to another marker of its colour (two
    // dot diameters; a lost one where it was last seen): which dot is whose is for the model
    // to say, so the model prediction is solved without it.
    [[nodiscard]] bool contested(std::size_t marker) const { return contested_[marker] != 0; }
    [[nodiscard]] const ChromaKernels& kernels() const { return *kernels_; }
    // Frame bytes the chroma kernels read for the last frame (follow() and recover(); a
    // window read twice counts twice): what `facebox bench` sets against its floor.
    [[nodiscard]] std::uint64_t bytesRead() const { return bytes_read_; }
    // The windows those bytes were read from, in the order read (what `facebox bench` times its
    // floor on), and how many reads did not fit in the preallocated list (0 but for frames of
    // many searches).
    [[nodiscard]] std::span<const Rect> windowsRead() const { return {reads_.data(), n_reads_}; }
    [[nodiscard]] std::size_t windowsDropped() const { return reads_dropped_; }
    // Use a specific kernel set (tests and benchmarks compare them).
    void setKernels(const ChromaKernels& kernels) { kernels_ = &kernels; }

private:
    struct State {
        Vec2 p0, p1, p2;   // last three positions, p0 newest
        int history = 0;   // how many of p0..p2 are valid
        int lost_frames = 0;
        bool tracked = false;
        // Adaptive windows: the dot's keyed mass in its own dot-sized window (a slow average;
        // 0 = not known yet) and the motion prediction's recent error per axis (px; peak-hold
        // with a slow decay; negative = not known: use the configured window).
        float dot_mass = 0.0F;
        // The dot's mass when first found after a reset (the rest pose: dots apart), which
        // bounds dot_mass: two dots that merged in one window must not make it grow to both.
        float dot_ref = 0.0F;
        float err_x = -1.0F;
        float err_y = -1.0F;
    };
    // The centre of mass of one marker's dot from `start`, passes in a w x h window: whether
    // mass was found, and where (c) with how much (mass). `first`, when given, is the w x h
    // window at `start` already computed.
    bool centreOfMass(const FrameView& frame, const MarkerDef& m, Vec2 start, int w, int h,
                      int passes, Vec2& c, float& mass, const Rect* first = nullptr);
    // The side of marker m's dot-sized window (adaptive windows), or its configured window's
    // when the dot is not known yet.
    [[nodiscard]] int fineWidth(std::size_t m) const;
    [[nodiscard]] int fineHeight(std::size_t m) const;

    // A blob of one colour that may be a lost marker's dot.
    struct Candidate {
        Vec2 pos;
        float mass = 0.0F;
        MarkerColor color = MarkerColor::Blue;
        bool split = false;  // one of two touching dots, already resolved: not refined again
    };
    // Marker `row` (an index into search_) may take candidate `cand` at squared distance cost.
    struct Pair {
        int row = 0;
        int cand = 0;
        float cost = 0.0F;
    };

    [[nodiscard]] Vec2 predict(const State& s) const;
    // The key of a colour for one window: the thesis' key, or in WindowLuma mode that key
    // scaled by the window's skin luma (chroma_key.hpp).
    [[nodiscard]] ChromaKey keyFor(const FrameView& frame, MarkerColor color,
                                   const Rect& window) const;
    void dropMergedMarkers(std::span<MarkerObservation> out);
    // by_x_ in the order of the markers' x (insertion sort); false if a position is not finite.
    bool sortByX(std::span<const MarkerObservation> out);
    // Touching dots of one colour: both centres from one 2-means over their keyed pixels.
    [[nodiscard]] float dotRadius(std::size_t m) const;
    bool splitPair(const FrameView& frame, std::size_t i, std::size_t j, Rect window, Vec2& a,
                   Vec2& b, float& mass_a, float& mass_b);
    // The halves of a split given so that b - a points the way the markers' rest positions do
    // (or, with a model, the way their predictions do).
    void keepOrder(std::size_t i, std::size_t j, Vec2& a, Vec2& b, float& mass_a, float& mass_b,
                   std::span<const Vec2> model) const;
    void resolveTouching(const FrameView& frame, std::span<MarkerObservation> out);
    // Two tracked neighbours of one colour that have swapped dots get their tracks swapped
    // back: by the model when it predicts both (the swap brings both nearer their
    // predictions), else when their order has flipped against the rest pose.
    void restoreOrder(std::span<MarkerObservation> out, std::span<const Vec2> model);
    void markContested(std::span<const MarkerObservation> out);
    // Of one dot two markers claim, whether it is the searching i's (tracked j holds it).
    [[nodiscard]] bool inFront(std::size_t i, std::size_t j, float d2_i, float d2_j) const;
    bool touchesTracked(std::size_t j, std::span<const MarkerObservation> out) const;
    // Before a searching marker looks for candidates: is its dot merged into the blob of a
    // tracked neighbour expected near it? Adds the split half; if the blob is one dot, it is
    // the one the model puts nearer (the neighbour may be dropped for it).
    bool splitFromNeighbour(const FrameView& frame, std::size_t m, int row,
                            std::span<const Vec2> model, std::span<MarkerObservation> out);
    void dropMarker(std::size_t m, std::span<MarkerObservation> out);
    // Where a marker should be without a model: its reference plus the offset of the nearest
    // tracked markers of its region, or plus `shift` (median of all) when none is tracked.
    [[nodiscard]] Vec2 neighbourExpectation(std::size_t m, std::span<const MarkerObservation> out,
                                            Vec2 shift) const;
    // Connected blobs of marker m's colour in a widened window around `anchor` that no tracked
    // marker outside the search claims: added to candidates_ and pairs_ for search row `row`.
    // Returns whether it found any.
    bool findCandidates(const FrameView& frame, std::size_t m, int row, Vec2 anchor,
                        std::span<const MarkerObservation> out);
    int addCandidate(Vec2 pos, float mass, MarkerColor color);
    void addPair(int row, int cand, float cost);
    // Assigns candidates to the search rows of one colour (assigned_[row] = candidate or -1).
    void assign(MarkerColor color);

    std::vector<MarkerDef> markers_;
    TrackingParams params_;
    void noteRead(const Rect& r);  // a kernel call's window: bytes_read_ and reads_
    // Marker i's first window this frame, w x h at motion_[i] (r): the adaptive size
    // (adaptive), or the configured one. Computed once a frame for every tracked marker, before
    // pass 1, which prefetches it a few markers ahead and then reads it.
    struct FirstWindow {
        Rect r;
        int w = 0;
        int h = 0;
        bool adaptive = false;
    };
    [[nodiscard]] FirstWindow firstWindow(const FrameView& frame, std::size_t i) const;
    void prefetchFirstWindow(const FrameView& frame, std::size_t i) const;
    std::vector<FirstWindow> first_;

    std::uint64_t bytes_read_ = 0;
    std::vector<Rect> reads_;
    std::size_t n_reads_ = 0;
    std::size_t reads_dropped_ = 0;
    ChromaKey keys_[2];
    const ChromaKernels* kernels_;
    std::vector<State> state_;
    std::vector<Vec2> reference_;      // rest layout for re-acquisition
    std::vector<Vec2> motion_;         // this frame's motion prediction per marker (pass 1)
    std::vector<Vec2> steady_;         // ... and without its acceleration term
    // Per marker, its nearest markers of the same region in the reference (-1: none), nearest
    // first: the no-model expectation of a lost marker follows them.
    static constexpr int kNeighbours = 8;
    std::vector<std::array<int, kNeighbours>> neighbours_;
    // Recovery scratch, sized at construction: the markers searched this frame (search rows),
    // their expectations, the candidates, the (row, candidate) pairs, the assignment, and the
    // assignment solver's arrays.
    std::vector<int> search_;
    std::size_t n_search_ = 0;
    std::vector<char> searched_;       // per marker: searching this frame
    std::vector<char> contested_;      // per marker: see contested()
    bool model_seen_ = false;          // the last recover() had a model
    bool order_checked_ = false;       // follow() checked the rest order (no model last frame)
    std::vector<Vec2> expected_;       // per search row
    std::vector<Candidate> candidates_;
    std::size_t n_candidates_ = 0;
    std::vector<Pair> pairs_;
    std::size_t n_pairs_ = 0;
    std::vector<int> assigned_;        // per search row: candidate, or -1
    // One colour's assignment: its search rows, search row -> local row, candidate -> local
    // column (-1: other colour) and back.
    std::vector<int> rows_of_color_, row_local_, local_, global_;
    std::vector<double> cost_, u_, v_, minv_;
    std::vector<int> p_, way_;
    std::vector<char> used_;
    // Scratch for re-acquisition, sized for the largest widened window.
    std::vector<float> scratch_weights_;
    std::vector<int> scratch_labels_;
    std::vector<int> scratch_stack_;
    std::vector<float> scratch_dx_, scratch_dy_;
    std::vector<char> scratch_bands_;  // re-acquisition: bands of rows that may hold blobs
    // The merge check: marker indices ordered by x (kept between frames, so re-sorting is
    // nearly free) and the candidate pairs it finds.
    std::vector<int> by_x_;
    // restoreOrder's pairs (i < j, same colour and region, near at rest) and their rest
    // directions (unit vectors from i to j).
    std::vector<std::pair<int, int>> order_pairs_;
    std::vector<Vec2> order_dirs_;
    std::size_t n_order_pairs_ = 0;
    std::vector<std::pair<int, int>> merge_pairs_;
};

}  // namespace facebox
