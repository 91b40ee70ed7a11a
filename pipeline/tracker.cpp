// Marker tracker: prediction, windowed centre of mass, lost flag, re-acquisition.
//
// Where the time goes (docs/PERFORMANCE.md): almost all of it in the moments kernel. Pass 1
// skips a second centre-of-mass pass when the re-centred window is the same rectangle (it
// would return the same centroid). Re-acquisition keys its widened window band by band, and
// only the bands where the vectorised kernel finds keyed mass: it used to key all of it with
// the scalar code, which made one lost marker cost more than tracking the other 40. The merge
// check sweeps the markers in x order instead of testing every pair (a 200-marker layout has
// 19900 pairs). None of this changes a result: every output is the same, bit for bit, as the
// straightforward version's.
#include "pipeline/tracker.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

namespace facebox {
namespace {

constexpr float kBlobThreshold = 0.25F;  // keyed weight that makes a pixel part of a blob
constexpr float kRecentre = 0.5F;        // px: a smaller shift needs no second pass
constexpr float kMerge2 = 4.0F;          // px^2: same-colour markers this close share a dot
// Adaptive windows: px around the dot's radius in its dot-sized window, and how fast the
// remembered prediction error decays per frame (a fast move keeps windows wide for a while).
constexpr float kFineMargin = 2.5F;
constexpr float kErrDecay = 0.85F;
// Markers whose first window is prefetched ahead of the one being measured.
constexpr std::size_t kPrefetchAhead = 3;
// Touching dots (Tracker::splitPair): at least kTwoDots dots' mass between two touching markers
// is two dots (two 9-px dots 5 px apart, overlapping, key to 1.67 dots). 2-means iterations at
// most.
constexpr float kTwoDots = 1.3F;
constexpr int kSplitIterations = 8;
constexpr float kOneDotSpread = 0.95F;  // x radius: one disc's halves are 0.85 radius apart
constexpr float kOneDotHalves = 0.85F;  // ... and an ellipse's along its long axis
constexpr float kDotGrowth = 1.25F;     // a dot's size against its first sight, at most
// Order: same-colour neighbours within this many windows at rest are checked for a swap; one
// whose order along its rest direction has reversed by more than kFlipMargin px, and turned
// more than kFlipAngle away from it, is swapped (a jaw drop takes the lower lip's dot below a
// jaw dot that sat beside and below it at rest: 90 degrees, not a swap).
constexpr float kOrderReach = 2.0F;
constexpr float kFlipMargin = 2.0F;
constexpr float kFlipCos = -0.5F;  // cos(kFlipAngle = 120 degrees)
// With a model: a swap must bring the pair this much nearer (sum of squared px) to the
// model's predictions; one dot two markers claim goes to the one the model puts nearer by
// this much (squared px), else to the upper one (inFront).
constexpr float kModelSwap2 = 4.0F;
constexpr float kContest2 = 1.0F;
// A contested or untrusted marker (recover) farther than this many of its dot's radii from the
// model's prediction searches: its dot may be another's.
constexpr float kContestedReach = 3.0F;
// Re-acquisition keys its window in bands of this many rows: the kernel is most efficient on
// whole rows, and a dot (about 10 px) then makes only 2 or 3 bands worth keying. (callgrind:
// 40 % fewer instructions than 16x16-px tiles, whose many small kernel calls cost more than
// the pixels they save.)
constexpr int kBandRows = 8;
// Recovery: candidates kept per searched marker (beyond that the window is noise, not dots),
// blobs within this distance of each other are one candidate, and up to this many markers of
// one colour are assigned optimally in one frame (more, after a global jump of a big layout:
// least distance first).
constexpr int kCandidatesPerMarker = 12;
constexpr float kSameBlob2 = 4.0F;  // px^2
constexpr int kMaxAssign = 48;
constexpr int kMaxAssignCols = kMaxAssign * (kCandidatesPerMarker + 1);
// Cost of leaving a marker unassigned, and of a pair outside a marker's gate (never taken).
constexpr double kUnassigned = 1e12;
constexpr double kForbidden = 1e15;

float dist2(Vec2 a, Vec2 b) {
    const float dx = a.x - b.x;
    const float dy = a.y - b.y;
    return dx * dx + dy * dy;
}

// Median of the first n values (reorders them).
float median(std::vector<float>& v, std::size_t n) {
    auto mid = v.begin() + static_cast<std::ptrdiff_t>(n / 2);
    std::nth_element(v.begin(), mid, v.begin() + static_cast<std::ptrdiff_t>(n));
    return *mid;
}

// Bytes of a YUYV frame inside a window (2 per pixel): what a kernel call reads.
std::uint64_t windowBytes(const Rect& r) {
    return r.empty() ? 0 : 2ULL * static_cast<std::uint64_t>(r.width()) *
                               static_cast<std::uint64_t>(r.height());
}

bool sameRect(const Rect& a, const Rect& b) {
    return a.x0 == b.x0 && a.y0 == b.y0 && a.x1 == b.x1 && a.y1 == b.y1;
}

}  // namespace

Tracker::Tracker(const Layout& layout, const TrackingParams& params)
    : markers_(layout.markers),
      params_(params),
      keys_{makeChromaKey(MarkerColor::Blue, params.threshold_low, params.threshold_high),
            makeChromaKey(MarkerColor::Green, params.threshold_low, params.threshold_high)},
      kernels_(&activeChromaKernels()),
      state_(layout.markers.size()),
      reference_(layout.markers.size()),
      scratch_dx_(layout.markers.size()),
      scratch_dy_(layout.markers.size()) {
    if (params_.threshold_high <= params_.threshold_low) {
        throw std::invalid_argument("tracking: threshold_high must exceed threshold_low");
    }
    if (!(params_.key_reference_luma > 0.0F && params_.key_reference_luma <= 1.0F)) {
        throw std::invalid_argument("tracking: key_reference_luma must be in (0, 1]");
    }
    params_.iterations = std::max(1, params_.iterations);
    std::size_t scratch = 0;
    for (const MarkerDef& m : markers_) {
        const auto w = static_cast<std::size_t>(std::ceil(m.window_w * params_.reacquire_scale));
        const auto h = static_cast<std::size_t>(std::ceil(m.window_h * params_.reacquire_scale));
        scratch = std::max(scratch, w * h);
    }
    scratch_weights_.resize(scratch);
    scratch_labels_.resize(scratch);
    scratch_stack_.resize(scratch);
    std::size_t bands = 0;
    for (const MarkerDef& m : markers_) {
        const auto h = static_cast<std::size_t>(std::ceil(m.window_h * params_.reacquire_scale));
        bands = std::max(bands, (h + kBandRows - 1) / kBandRows);
    }
    scratch_bands_.resize(bands);
    // Room for every read of a frame in steady tracking and a few searches (more are counted
    // in bytes_read_ and reads_dropped_ only).
    reads_.resize(markers_.size() * (8 + 2 * bands));
    by_x_.resize(markers_.size());
    for (std::size_t i = 0; i < by_x_.size(); ++i) by_x_[i] = static_cast<int>(i);
    merge_pairs_.resize(markers_.size());
    order_pairs_.resize(markers_.size() * kNeighbours);
    order_dirs_.resize(markers_.size() * kNeighbours);
    const std::size_t n = markers_.size();
    motion_.resize(n);
    steady_.resize(n);
    first_.resize(n);
    neighbours_.resize(n);
    search_.resize(n);
    expected_.resize(n);
    searched_.resize(n);
    contested_.assign(n, 0);
    assigned_.resize(n);
    candidates_.resize(n * kCandidatesPerMarker);
    pairs_.resize(n * kCandidatesPerMarker);
    rows_of_color_.resize(n);
    row_local_.resize(n);
    local_.resize(candidates_.size());
    global_.resize(candidates_.size());
    const std::size_t rows = std::min<std::size_t>(n, kMaxAssign);
    const std::size_t cols = std::min<std::size_t>(candidates_.size(), kMaxAssignCols) + rows;
    cost_.resize(rows * cols);
    u_.resize(rows + 1);
    v_.resize(cols + 1);
    minv_.resize(cols + 1);
    p_.resize(cols + 1);
    way_.resize(cols + 1);
    used_.resize(std::max(cols + 1, candidates_.size()));
    std::vector<Vec2> nominal;
    nominal.reserve(markers_.size());
    for (const MarkerDef& m : markers_) nominal.push_back(m.at);
    reset(nominal);
}

void Tracker::reset(std::span<const Vec2> start) {
    if (start.size() != markers_.size()) {
        throw std::invalid_argument("tracker: start positions do not match the layout");
    }
    for (std::size_t i = 0; i < markers_.size(); ++i) {
        state_[i] = State{start[i], start[i], start[i], 1, 0, true};
        reference_[i] = start[i];
        motion_[i] = start[i];
        steady_[i] = start[i];
    }
    // Nearest markers of the same region (an insertion into a short sorted list; O(n^2) once,
    // not per frame).
    for (std::size_t i = 0; i < markers_.size(); ++i) {
        std::array<int, kNeighbours>& nb = neighbours_[i];
        std::array<float, kNeighbours> d2{};
        nb.fill(-1);
        d2.fill(INFINITY);
        for (std::size_t j = 0; j < markers_.size(); ++j) {
            if (j == i || markers_[j].region != markers_[i].region) continue;
            const float d = dist2(reference_[i], reference_[j]);
            if (!(d < d2[kNeighbours - 1])) continue;
            int k = kNeighbours - 1;
            for (; k > 0 && d2[k - 1] > d; --k) {
                d2[k] = d2[k - 1];
                nb[k] = nb[k - 1];
            }
            d2[k] = d;
            nb[k] = static_cast<int>(j);
        }
    }
    // Order pairs: each marker with its same-colour neighbours (of its region) within
    // kOrderReach windows at rest.
    n_order_pairs_ = 0;
    for (std::size_t i = 0; i < markers_.size(); ++i) {
        const MarkerDef& m = markers_[i];
        const float reach = kOrderReach * static_cast<float>(std::max(m.window_w, m.window_h));
        for (const int j : neighbours_[i]) {
            if (j < 0) break;
            const auto uj = static_cast<std::size_t>(j);
            if (markers_[uj].color != m.color) continue;
            // Each pair once: from the lower index, or from the higher if the lower's list
            // does not hold it.
            const auto& back = neighbours_[uj];
            if (uj < i && std::find(back.begin(), back.end(), static_cast<int>(i)) != back.end()) {
                continue;
            }
            const float d = std::sqrt(dist2(reference_[i], reference_[uj]));
            if (d > reach || d < 1e-3F || n_order_pairs_ == order_pairs_.size()) continue;
            order_pairs_[n_order_pairs_] = {static_cast<int>(i), j};
            order_dirs_[n_order_pairs_++] = (1.0F / d) * (reference_[uj] - reference_[i]);
        }
    }
}

Vec2 Tracker::predict(const State& s) const {
    if (params_.prediction == Prediction::None || s.history < 2) return s.p0;
    const Vec2 v0 = s.p0 - s.p1;
    if (params_.prediction == Prediction::Velocity || s.history < 3) return s.p0 + v0;
    // Thesis: acceleration = change of velocity; new velocity = velocity + acceleration.
    const Vec2 a = v0 - (s.p1 - s.p2);
    return s.p0 + v0 + a;
}

void Tracker::track(const FrameView& frame, std::span<MarkerObservation> out) {
    follow(frame, out);
    recover(frame, {}, out);
}

void Tracker::noteRead(const Rect& r) {
    bytes_read_ += windowBytes(r);
    if (n_reads_ < reads_.size()) {
        reads_[n_reads_++] = r;
    } else {
        ++reads_dropped_;
    }
}

Tracker::FirstWindow Tracker::firstWindow(const FrameView& frame, std::size_t i) const {
    const State& s = state_[i];
    const MarkerDef& m = markers_[i];
    FirstWindow f{{}, m.window_w, m.window_h, false};
    if (params_.adaptive_windows && s.dot_mass > 0.0F && s.err_x >= 0.0F) {
        const float r = std::sqrt(s.dot_mass / std::numbers::pi_v<float>) + kFineMargin;
        f.w = std::min(m.window_w, 2 * static_cast<int>(std::ceil(r + 2.0F * s.err_x)));
        f.h = std::min(m.window_h, 2 * static_cast<int>(std::ceil(r + 2.0F * s.err_y)));
        f.adaptive = true;
    }
    f.r = centredWindow(motion_[i], f.w, f.h, frame.width, frame.height);
    return f;
}

// A camera's frame arrives in memory, not in the caches: each window's first read misses on
// every line. The misses of one marker's first window are issued while earlier markers are
// measured (the kernels' compute hides them); without this a frame's ~1,000 lines are waited
// for one window at a time (docs/PERFORMANCE.md has the figures).
void Tracker::prefetchFirstWindow(const FrameView& frame, std::size_t i) const {
    if (state_[i].tracked) prefetchWindow(frame, first_[i].r, true);
}

void Tracker::follow(const FrameView& frame, std::span<MarkerObservation> out) {
    bytes_read_ = 0;
    n_reads_ = 0;
    reads_dropped_ = 0;
    const std::size_t n = markers_.size();
    // Every tracked marker's prediction first, so that each marker's first window can be
    // prefetched while the markers before it are measured (below).
    for (std::size_t i = 0; i < n; ++i) {
        const State& s = state_[i];
        if (!s.tracked) {
            motion_[i] = steady_[i] = s.p0;
            continue;
        }
        motion_[i] = predict(s);
        steady_[i] = params_.prediction == Prediction::Acceleration && s.history >= 3
                         ? s.p0 + (s.p0 - s.p1)
                         : motion_[i];
        first_[i] = firstWindow(frame, i);
    }
    for (std::size_t i = 0; i < std::min(n, kPrefetchAhead); ++i) prefetchFirstWindow(frame, i);
    // Pass 1: every marker that was tracked last frame follows its prediction.
    for (std::size_t i = 0; i < n; ++i) {
        if (i + kPrefetchAhead < n) prefetchFirstWindow(frame, i + kPrefetchAhead);
        State& s = state_[i];
        const MarkerDef& m = markers_[i];
        if (!s.tracked) {
            ++s.lost_frames;
            out[i] = MarkerObservation{s.p0, 0.0F, true};
            continue;
        }
        const Vec2 p = motion_[i];
        Vec2 c = p;
        float mass = 0.0F;
        bool found = false;
        const FirstWindow& first = first_[i];
        const int w = first.w;
        const int h = first.h;
        bool small = false;  // found in a window not much larger than the dot's own
        if (first.adaptive) {
            // A window the dot fits in with room for the prediction's recent error; a dot cut
            // by it (or missed) is looked for again in the configured window.
            found = centreOfMass(frame, m, p, w, h, params_.iterations, c, mass, &first.r);
            if (found && mass < 0.5F * s.dot_mass && (w < m.window_w || h < m.window_h)) {
                found = false;
            }
            small = found && w <= fineWidth(i) + 2 && h <= fineHeight(i) + 2;
        }
        if (!found) {
            c = p;
            found = centreOfMass(frame, m, p, m.window_w, m.window_h, params_.iterations, c, mass,
                                 first.adaptive ? nullptr : &first.r);
        }
        if (found && params_.adaptive_windows) {
            if (s.dot_ref <= 0.0F) {
                // First sight: the dot's own mass, shrinking the window from the configured
                // one's (which may hold a neighbour's dot too) to the dot's size, from where
                // the marker was expected (the configured window's centre of mass may lie
                // between its dot and the neighbour's).
                s.dot_mass = mass;
                Vec2 from = p;
                for (int k = 0; k < 3; ++k) {
                    Vec2 at = from;
                    float m0 = 0.0F;
                    if (!centreOfMass(frame, m, from, fineWidth(i), fineHeight(i), 2, at, m0)) break;
                    from = c = at;
                    s.dot_mass = mass = m0;
                }
                s.dot_ref = s.dot_mass;
                small = true;
            }
            // The final centre in a dot-sized window: another dot near the edge of a larger
            // window would pull the centre of mass toward itself. Nothing there: the larger
            // window's centre fell between two dots (its own and a neighbour's, the jaw moving
            // 20-30 px a frame), which is no dot, and the marker is lost (recover() then looks
            // where the model puts it) instead of tracked 10-20 px off on the gap.
            if (!small) {
                Vec2 fine = c;
                float fine_mass = 0.0F;
                found = centreOfMass(frame, m, c, fineWidth(i), fineHeight(i), 2, fine, fine_mass);
                if (found) {
                    c = fine;
                    mass = fine_mass;
                }
            }
        }
        if (found && params_.adaptive_windows) {
            s.dot_mass = std::clamp(s.dot_mass + 0.1F * (mass - s.dot_mass), 0.3F * s.dot_ref,
                                    1.25F * s.dot_ref);
            const float ex = std::abs(c.x - p.x);
            const float ey = std::abs(c.y - p.y);
            s.err_x = s.err_x < 0.0F ? ex : std::max(ex, kErrDecay * s.err_x);
            s.err_y = s.err_y < 0.0F ? ey : std::max(ey, kErrDecay * s.err_y);
        }
        if (found) {
            s.p2 = s.p1;
            s.p1 = s.p0;
            s.p0 = c;
            s.history = std::min(s.history + 1, 3);
            s.lost_frames = 0;
            out[i] = MarkerObservation{c, mass, false};
        } else {
            s.tracked = false;
            s.history = 1;
            s.lost_frames = 1;
            s.err_x = s.err_y = -1.0F;
            out[i] = MarkerObservation{s.p0, mass, true};
        }
    }
    resolveTouching(frame, out);
    // With a model, recover() settles whose dot is whose (the rest order is a guess the model
    // does not need: a lip curling down over the chin passes the chin's dot).
    order_checked_ = !model_seen_;
    if (order_checked_) restoreOrder(out, {});
    dropMergedMarkers(out);
    markContested(out);
}

void Tracker::markContested(std::span<const MarkerObservation> out) {
    const std::size_t n = markers_.size();
    std::fill(contested_.begin(), contested_.end(), 0);
    if (!params_.adaptive_windows) return;  // no dot sizes
    float r_max = 0.0F;
    for (std::size_t i = 0; i < n; ++i) {
        if (!out[i].lost) r_max = std::max(r_max, dotRadius(i));
    }
    if (r_max <= 0.0F || !sortByX(out)) return;
    const float reach = 4.0F * r_max + kFineMargin;
    for (std::size_t a = 0; a < n; ++a) {
        const auto i = static_cast<std::size_t>(by_x_[a]);
        if (state_[i].dot_ref <= 0.0F) continue;
        for (std::size_t b = a + 1; b < n; ++b) {
            const auto j = static_cast<std::size_t>(by_x_[b]);
            if (out[j].pos.x - out[i].pos.x > reach) break;
            if ((out[i].lost && out[j].lost) || state_[j].dot_ref <= 0.0F ||
                markers_[j].color != markers_[i].color) {
                continue;
            }
            const float near = 2.0F * (dotRadius(i) + dotRadius(j)) + kFineMargin;
            if (dist2(out[i].pos, out[j].pos) < near * near) {
                contested_[i] = out[i].lost ? 0 : 1;
                contested_[j] = out[j].lost ? 0 : 1;
            }
        }
    }
}

bool Tracker::centreOfMass(const FrameView& frame, const MarkerDef& m, Vec2 start, int w, int h,
                           int passes, Vec2& c, float& mass, const Rect* first) {
    const auto windowAt = [&](Vec2 at) {
        return centredWindow(at, w, h, frame.width, frame.height);
    };
    bool found = false;
    c = start;
    Rect r = first != nullptr ? *first : windowAt(c);
    for (int it = 0; it < passes; ++it) {
        if (r.empty()) break;
        const WindowMoments wm = kernels_->moments(frame, r, keyFor(frame, m.color, r));
        noteRead(r);
        if (wm.mass < params_.min_mass) break;
        const Vec2 next{static_cast<float>(wm.sum_x / wm.mass),
                        static_cast<float>(wm.sum_y / wm.mass)};
        const float shift2 = dist2(next, c);
        c = next;
        mass = static_cast<float>(wm.mass);
        found = true;
        // Centroid near the window centre: the dot was not cut, another pass changes nothing.
        if (shift2 < kRecentre * kRecentre) break;
        // Nor does it if the re-centred window is the same rectangle.
        const Rect again = windowAt(c);
        if (sameRect(again, r)) break;
        r = again;
    }
    return found;
}

int Tracker::fineWidth(std::size_t i) const {
    const State& s = state_[i];
    if (!params_.adaptive_windows || s.dot_mass <= 0.0F) return markers_[i].window_w;
    const float r = std::sqrt(s.dot_mass / std::numbers::pi_v<float>);
    return std::min(markers_[i].window_w, 2 * static_cast<int>(std::ceil(r + kFineMargin)));
}

int Tracker::fineHeight(std::size_t i) const {
    const State& s = state_[i];
    if (!params_.adaptive_windows || s.dot_mass <= 0.0F) return markers_[i].window_h;
    const float r = std::sqrt(s.dot_mass / std::numbers::pi_v<float>);
    return std::min(markers_[i].window_h, 2 * static_cast<int>(std::ceil(r + kFineMargin)));
}

ChromaKey Tracker::keyFor(const FrameView& frame, MarkerColor color, const Rect& window) const {
    const ChromaKey& key = keys_[color == MarkerColor::Blue ? 0 : 1];
    if (params_.key == KeyMode::Chroma) return key;
    return windowLumaKey(key, windowSkinLuma(frame, window), params_.key_reference_luma);
}

bool Tracker::trusted(std::size_t i, const MarkerObservation& o) const {
    if (o.lost) return false;
    const MarkerDef& m = markers_[i];
    const auto near = [&](Vec2 p) {
        return std::abs(o.pos.x - p.x) <= 0.25F * static_cast<float>(m.window_w) &&
               std::abs(o.pos.y - p.y) <= 0.25F * static_cast<float>(m.window_h);
    };
    // Near the prediction without its acceleration term too: the thesis' term overshoots a
    // fast reversal, and a window put there can hold a neighbour's dot.
    return near(motion_[i]) && near(steady_[i]);
}

void Tracker::dropMarker(std::size_t k, std::span<MarkerObservation> out) {
    State& s = state_[k];
    s.p0 = s.p1;  // back to the last position before the jump
    s.tracked = false;
    s.history = 1;
    s.lost_frames = 1;
    out[k] = MarkerObservation{s.p0, 0.0F, true};
}

// Two markers of one colour on the same dot: the one farther from where the layout expects
// it has jumped onto its neighbour and is lost. The pairs are those of the plain double loop
//     for i < j, both tracked, same colour, dist2 <= kMerge2: drop one (if i, go to next i)
// taken in the same (i, j) order, so the outcome is the same, but found by sweeping the
// markers in x order: only markers less than 2.5 px apart in x are compared, not all n^2 / 2
// pairs.
bool Tracker::sortByX(std::span<const MarkerObservation> out) {
    const std::size_t n = markers_.size();
    // A non-finite position (a centroid of zero mass, possible only with min_mass = 0) has no
    // place in an order.
    bool finite = true;
    for (std::size_t i = 0; i < n; ++i) {
        finite = finite && std::isfinite(out[i].pos.x) && std::isfinite(out[i].pos.y);
    }
    // Insertion sort: the order barely changes between frames.
    for (std::size_t a = 1; a < n && finite; ++a) {
        const int v = by_x_[a];
        const float x = out[v].pos.x;
        std::size_t b = a;
        for (; b > 0 && out[by_x_[b - 1]].pos.x > x; --b) by_x_[b] = by_x_[b - 1];
        by_x_[b] = v;
    }
    return finite;
}

void Tracker::dropMergedMarkers(std::span<MarkerObservation> out) {
    const std::size_t n = markers_.size();
    // The plain loop below (taken for non-finite positions) treats them as close to everything.
    const bool finite = sortByX(out);
    std::size_t pairs = 0;
    bool overflow = false;
    for (std::size_t a = 0; a < n && finite && !overflow; ++a) {
        const int i = by_x_[a];
        if (out[i].lost) continue;
        const Vec2 p = out[i].pos;
        // |dx| <= 2 px for any pair within kMerge2; the margin covers rounding.
        for (std::size_t b = a + 1; b < n && out[by_x_[b]].pos.x - p.x <= 2.5F; ++b) {
            const int j = by_x_[b];
            if (out[j].lost || markers_[j].color != markers_[i].color) continue;
            if (dist2(p, out[j].pos) > kMerge2) continue;
            if (pairs == merge_pairs_.size()) {
                overflow = true;
                break;
            }
            merge_pairs_[pairs++] = {std::min(i, j), std::max(i, j)};
        }
    }
    if (!finite || overflow) {  // the plain double loop
        for (std::size_t i = 0; i < n; ++i) {
            if (out[i].lost) continue;
            for (std::size_t j = i + 1; j < n; ++j) {
                if (out[j].lost || markers_[j].color != markers_[i].color) continue;
                if (dist2(out[i].pos, out[j].pos) > kMerge2) continue;
                const bool drop_i =
                    dist2(out[i].pos, reference_[i]) > dist2(out[j].pos, reference_[j]);
                dropMarker(drop_i ? i : j, out);
                if (drop_i) break;
            }
        }
        return;
    }
    std::sort(merge_pairs_.begin(), merge_pairs_.begin() + static_cast<std::ptrdiff_t>(pairs));
    for (std::size_t q = 0; q < pairs; ++q) {
        const auto [i, j] = merge_pairs_[q];
        // An earlier pair may have dropped one of them (tracked positions never change here).
        if (out[i].lost || out[j].lost) continue;
        const bool drop_i = dist2(out[i].pos, reference_[i]) > dist2(out[j].pos, reference_[j]);
        dropMarker(static_cast<std::size_t>(drop_i ? i : j), out);
    }
}

float Tracker::dotRadius(std::size_t m) const {
    return std::sqrt(std::max(state_[m].dot_ref, 0.0F) / std::numbers::pi_v<float>);
}

// Two dots of one colour that touch or overlap (the lower lip's rolled onto the chin's, lips
// pressed together) are one blob to a centre of mass: each marker's window holds part of the
// other's dot, both centres are pulled toward the middle, and a lost one finds its dot
// "claimed". Both centres come instead from a weighted 2-means over the blob's keyed pixels
// (each pixel to the nearer centre; pixels farther than a dot radius + kFineMargin from both
// are a third dot's and left out), started from a and b. Hand-written: two clusters over a
// few hundred weights in preallocated memory (cv::kmeans allocates and takes no weights).
// On two overlapping discs the halves' centroids lean outward by a little (0.5 px at 5 px
// apart, 9 px dots; none once they only touch). Returns false if the pixels hold one dot: less
// mass than kTwoDots dots, or halves as close as one disc's own halves (0.85 radius).
bool Tracker::splitPair(const FrameView& frame, std::size_t i, std::size_t j, Rect window,
                        Vec2& a, Vec2& b, float& mass_a, float& mass_b) {
    mass_a = mass_b = 0.0F;
    const Rect r{std::max(window.x0, 0), std::max(window.y0, 0), std::min(window.x1, frame.width),
                 std::min(window.y1, frame.height)};
    if (r.empty() ||
        static_cast<std::size_t>(r.width()) * static_cast<std::size_t>(r.height()) >
            scratch_weights_.size()) {
        return false;
    }
    float* const weights = scratch_weights_.data();
    const int rw = r.width();
    keyWindow(frame, r, keyFor(frame, markers_[i].color, r), weights, rw);
    noteRead(r);
    const float ri = dotRadius(i);
    const float rj = dotRadius(j);
    const float reach_a2 = (ri + kFineMargin) * (ri + kFineMargin);
    const float reach_b2 = (rj + kFineMargin) * (rj + kFineMargin);
    for (int it = 0; it < kSplitIterations; ++it) {
        double sa = 0.0, sax = 0.0, say = 0.0, sb = 0.0, sbx = 0.0, sby = 0.0;
        for (int py = 0; py < r.height(); ++py) {
            const float* const line = weights + static_cast<std::ptrdiff_t>(py) * rw;
            const auto y = static_cast<float>(r.y0 + py);
            for (int px = 0; px < rw; ++px) {
                const float v = line[px];
                if (v <= 0.0F) continue;
                const Vec2 p{static_cast<float>(r.x0 + px), y};
                const float da = dist2(p, a);
                const float db = dist2(p, b);
                if (da <= db) {
                    if (da > reach_a2) continue;
                    sa += v;
                    sax += v * p.x;
                    say += v * p.y;
                } else {
                    if (db > reach_b2) continue;
                    sb += v;
                    sbx += v * p.x;
                    sby += v * p.y;
                }
            }
        }
        mass_a = static_cast<float>(sa);
        mass_b = static_cast<float>(sb);
        if (sa < params_.min_mass || sb < params_.min_mass) return false;
        const Vec2 na{static_cast<float>(sax / sa), static_cast<float>(say / sa)};
        const Vec2 nb{static_cast<float>(sbx / sb), static_cast<float>(sby / sb)};
        const float moved = std::max(dist2(na, a), dist2(nb, b));
        a = na;
        b = nb;
        if (moved < 0.01F) break;  // 0.1 px
    }
    // Two dots hold more than one dot's mass (either's: their sizes differ with the angle
    // they are seen at) and lie farther apart than the halves of one disc of their total
    // mass (4r/3pi either side of its centre: 0.85 r apart).
    const float mass = mass_a + mass_b;
    if (dist2(a, b) < kOneDotSpread * kOneDotSpread * mass / std::numbers::pi_v<float>) {
        return false;
    }
    if (mass >= kTwoDots * std::min(state_[i].dot_ref, state_[j].dot_ref)) return true;
    // Less mass than two dots as first seen: dots seen at a slant (the lower lip's, rolled
    // down onto the chin's) are smaller, and partly hidden behind each other. Still two if the
    // halves lie farther apart than the halves of any one dot can: a dot seen obliquely is
    // narrower, never longer than when first seen (kDotGrowth: closer to the camera).
    const float r_one = std::sqrt(std::max(state_[i].dot_ref, state_[j].dot_ref) /
                                  std::numbers::pi_v<float>);
    const float one_dot = kOneDotHalves * kDotGrowth * r_one;
    return dist2(a, b) > one_dot * one_dot;
}

// Which half is whose: the halves are given so that b - a points the way the model's
// predictions of the two markers do, or without them the way their rest positions do
// (neighbouring dots on skin mostly keep their order: a fast jaw drop can carry the lower
// lip's dot past its prediction onto the chin's, but the lip's dot stays above the chin's
// unless it curls past it, which the model knows).
void Tracker::keepOrder(std::size_t i, std::size_t j, Vec2& a, Vec2& b, float& mass_a,
                        float& mass_b, std::span<const Vec2> model) const {
    Vec2 order = reference_[j] - reference_[i];
    if (model.size() == markers_.size()) {
        const Vec2 d = model[j] - model[i];
        if (std::isfinite(d.x) && std::isfinite(d.y)) order = d;
    }
    const Vec2 now = b - a;
    if (now.x * order.x + now.y * order.y < 0.0F) {
        std::swap(a, b);
        std::swap(mass_a, mass_b);
    }
}

void Tracker::restoreOrder(std::span<MarkerObservation> out, std::span<const Vec2> model) {
    const bool have_model = model.size() == markers_.size();
    const auto finite = [](Vec2 p) { return std::isfinite(p.x) && std::isfinite(p.y); };
    for (std::size_t q = 0; q < n_order_pairs_; ++q) {
        const auto i = static_cast<std::size_t>(order_pairs_[q].first);
        const auto j = static_cast<std::size_t>(order_pairs_[q].second);
        if (out[i].lost || out[j].lost) continue;
        if (have_model && finite(model[i]) && finite(model[j])) {
            const float kept = dist2(out[i].pos, model[i]) + dist2(out[j].pos, model[j]);
            const float swapped = dist2(out[j].pos, model[i]) + dist2(out[i].pos, model[j]);
            if (swapped + kModelSwap2 >= kept) continue;
        } else {
            const Vec2 d = out[j].pos - out[i].pos;
            const Vec2 u = order_dirs_[q];
            const float along = d.x * u.x + d.y * u.y;
            if (along >= -kFlipMargin ||
                along * along < kFlipCos * kFlipCos * (d.x * d.x + d.y * d.y)) {
                continue;
            }
        }
        // The track (positions, prediction error) goes with the dot; the dot's size stays
        // with its marker.
        State& a = state_[i];
        State& b = state_[j];
        std::swap(a.p0, b.p0);
        std::swap(a.p1, b.p1);
        std::swap(a.p2, b.p2);
        std::swap(a.history, b.history);
        std::swap(a.err_x, b.err_x);
        std::swap(a.err_y, b.err_y);
        std::swap(motion_[i], motion_[j]);
        std::swap(out[i], out[j]);
    }
}

void Tracker::resolveTouching(const FrameView& frame, std::span<MarkerObservation> out) {
    if (!params_.adaptive_windows) return;
    const std::size_t n = markers_.size();
    float r_max = 0.0F;
    for (std::size_t i = 0; i < n; ++i) {
        if (!out[i].lost) r_max = std::max(r_max, dotRadius(i));
    }
    if (r_max <= 0.0F || !sortByX(out)) return;
    const float reach = 2.0F * r_max + kFineMargin;
    const auto place = [&](std::size_t m, Vec2 c, float mass) {
        out[m].pos = c;
        out[m].mass = mass;
        state_[m].p0 = c;
    };
    for (std::size_t a = 0; a < n; ++a) {
        const auto i = static_cast<std::size_t>(by_x_[a]);
        for (std::size_t b = a + 1; b < n; ++b) {
            if (out[i].lost || state_[i].dot_ref <= 0.0F) break;
            const auto j = static_cast<std::size_t>(by_x_[b]);
            if (out[j].pos.x - out[i].pos.x > reach) break;
            if (out[j].lost || state_[j].dot_ref <= 0.0F || markers_[j].color != markers_[i].color) {
                continue;
            }
            const float ri = dotRadius(i);
            const float rj = dotRadius(j);
            const float touch = ri + rj + kFineMargin;
            if (dist2(out[i].pos, out[j].pos) >= touch * touch) continue;
            // Started from the motion predictions (each window's own centre of mass leans
            // toward the other dot, or both already sit on the middle of the pair), spread
            // along the rest direction if those coincide.
            Vec2 ci = motion_[i];
            Vec2 cj = motion_[j];
            if (dist2(ci, cj) < 0.25F * (ri + rj) * (ri + rj)) {
                const Vec2 mid = 0.5F * (ci + cj);
                const Vec2 rest = reference_[j] - reference_[i];
                const float len = std::sqrt(rest.x * rest.x + rest.y * rest.y);
                const Vec2 u = len > 1e-3F ? (1.0F / len) * rest : Vec2{0.0F, 1.0F};
                ci = mid - (0.25F * (ri + rj)) * u;
                cj = mid + (0.25F * (ri + rj)) * u;
            }
            const float ext = std::max(ri, rj) + kFineMargin + 1.0F;
            // Around where the windows found them and where they were expected.
            const float x0 = std::min({ci.x, cj.x, out[i].pos.x, out[j].pos.x});
            const float y0 = std::min({ci.y, cj.y, out[i].pos.y, out[j].pos.y});
            const float x1 = std::max({ci.x, cj.x, out[i].pos.x, out[j].pos.x});
            const float y1 = std::max({ci.y, cj.y, out[i].pos.y, out[j].pos.y});
            const Rect box{static_cast<int>(std::floor(x0 - ext)), static_cast<int>(std::floor(y0 - ext)),
                           static_cast<int>(std::ceil(x1 + ext)) + 1,
                           static_cast<int>(std::ceil(y1 + ext)) + 1};
            float mi = 0.0F;
            float mj = 0.0F;
            if (splitPair(frame, i, j, box, ci, cj, mi, mj)) {
                keepOrder(i, j, ci, cj, mi, mj, {});
                place(i, ci, mi);
                place(j, cj, mj);
                continue;
            }
            // Not looked at (no mass: the box left the frame or outgrew the scratch buffer):
            // both stay as they are.
            if (mi + mj <= 0.0F) continue;
            // One dot (the other hidden behind it, or off the frame): it stays with the marker
            // whose motion predicted it better.
            const bool drop_i = dist2(out[i].pos, motion_[i]) > dist2(out[j].pos, motion_[j]);
            dropMarker(drop_i ? i : j, out);
        }
    }
}

bool Tracker::splitFromNeighbour(const FrameView& frame, std::size_t mi, int row,
                                 std::span<const Vec2> model, std::span<MarkerObservation> out) {
    if (!params_.adaptive_windows || state_[mi].dot_ref <= 0.0F) return false;
    const Vec2 expected = expected_[static_cast<std::size_t>(row)];
    const float ri = dotRadius(mi);
    for (std::size_t j = 0; j < markers_.size(); ++j) {
        if (j == mi || out[j].lost || searched_[j] != 0 || markers_[j].color != markers_[mi].color ||
            state_[j].dot_ref <= 0.0F) {
            continue;
        }
        // Any tracked neighbour near where this marker is expected may hold both dots in one
        // blob (its dot-sized window, on the blob's middle, shows only one dot's mass), unless
        // it touches a tracked marker of its own: that pair was split while tracking.
        const float rj = dotRadius(j);
        const float gate = 2.0F * (ri + rj) + kFineMargin;
        const Vec2 pj = out[j].pos;
        const float d2 = dist2(pj, expected);
        if (d2 >= gate * gate || touchesTracked(j, out)) continue;
        // j's centre lies between the two dots: start the halves on either side of it, toward
        // where this marker is expected.
        const float d = std::sqrt(d2);
        const Vec2 u = d > 1e-3F ? (1.0F / d) * (expected - pj) : Vec2{0.0F, 1.0F};
        const float s = 0.25F * (ri + rj);
        Vec2 ca = pj + s * u;
        Vec2 cb = pj - s * u;
        const auto ext = static_cast<int>(std::ceil(ri + rj + std::max(ri, rj) + kFineMargin));
        const Rect box = centredWindow(pj, 2 * ext + 1, 2 * ext + 1, frame.width, frame.height);
        float ma = 0.0F;
        float mb = 0.0F;
        if (!splitPair(frame, mi, j, box, ca, cb, ma, mb)) {
            // One dot, two claims (one dot hidden behind the other): it is the one the model
            // puts nearer (inFront). The other is lost, and this marker looks for its dot as
            // usual.
            if (ma + mb > 0.0F && model.size() == markers_.size() && std::isfinite(model[j].x) &&
                std::isfinite(model[j].y) &&
                inFront(mi, j, dist2(pj, expected), dist2(pj, model[j]))) {
                dropMarker(j, out);
                return false;
            }
            continue;
        }
        keepOrder(mi, j, ca, cb, ma, mb, model);
        out[j].pos = cb;
        out[j].mass = mb;
        state_[j].p0 = cb;
        const int cand = addCandidate(ca, ma, markers_[mi].color);
        if (cand < 0) return false;
        candidates_[static_cast<std::size_t>(cand)].split = true;
        addPair(row, cand, dist2(ca, expected));
        return true;
    }
    return false;
}

// One dot that a searching marker i and the tracked j holding it both claim, the dot d2_i and
// d2_j (squared px) from where each is expected: whether it is i's, the other hidden behind
// it. The one the model puts nearer by kContest2; within that, the one above the other at
// rest. Of two dots on a face seen from the helmet the upper one is in front when one covers
// the other: the lower lip curling down covers the chin's dot, the upper lip the lower lip's,
// a chin pushed up goes behind the lower lip. (Measured on the rig's recorded performance: a
// lip dot 1-4 px from a chin dot, the two predictions either side of the blob; the tie went
// to whoever held the blob, the chin, for 11 frames.) Up is the picture's: the camera is worn
// upright.
bool Tracker::inFront(std::size_t i, std::size_t j, float d2_i, float d2_j) const {
    const bool upper = reference_[i].y < reference_[j].y;
    return upper ? d2_i < d2_j + kContest2 : d2_i + kContest2 < d2_j;
}

// A tracked marker touching another tracked one of its colour: the two dots were resolved
// together (resolveTouching), so the blob holds no third dot for a lost marker.
bool Tracker::touchesTracked(std::size_t j, std::span<const MarkerObservation> out) const {
    const float rj = dotRadius(j);
    for (std::size_t k = 0; k < markers_.size(); ++k) {
        if (k == j || out[k].lost || markers_[k].color != markers_[j].color) continue;
        const float touch = rj + dotRadius(k) + kFineMargin;
        if (dist2(out[k].pos, out[j].pos) < touch * touch) return true;
    }
    return false;
}

Vec2 Tracker::neighbourExpectation(std::size_t m, std::span<const MarkerObservation> out,
                                   Vec2 shift) const {
    // The mean offset of up to three tracked neighbours, nearest first.
    Vec2 sum{};
    int k = 0;
    for (const int j : neighbours_[m]) {
        if (j < 0 || k == 3) break;
        if (out[static_cast<std::size_t>(j)].lost) continue;
        sum = sum + (out[static_cast<std::size_t>(j)].pos - reference_[static_cast<std::size_t>(j)]);
        ++k;
    }
    return k > 0 ? reference_[m] + (1.0F / static_cast<float>(k)) * sum : reference_[m] + shift;
}

int Tracker::addCandidate(Vec2 pos, float mass, MarkerColor color) {
    // One dot found from two windows (or cut differently by them) is one candidate.
    for (std::size_t c = 0; c < n_candidates_; ++c) {
        if (candidates_[c].color == color && dist2(candidates_[c].pos, pos) < kSameBlob2) {
            return static_cast<int>(c);
        }
    }
    if (n_candidates_ == candidates_.size()) return -1;  // pathological: a window of noise
    candidates_[n_candidates_] = Candidate{pos, mass, color, false};
    return static_cast<int>(n_candidates_++);
}

void Tracker::addPair(int row, int cand, float cost) {
    // A row's pairs are the last ones added; keep its kCandidatesPerMarker nearest.
    std::size_t first = n_pairs_;
    while (first > 0 && pairs_[first - 1].row == row) --first;
    for (std::size_t q = first; q < n_pairs_; ++q) {
        if (pairs_[q].cand == cand) {
            pairs_[q].cost = std::min(pairs_[q].cost, cost);
            return;
        }
    }
    if (n_pairs_ - first < static_cast<std::size_t>(kCandidatesPerMarker)) {
        if (n_pairs_ == pairs_.size()) return;
        pairs_[n_pairs_++] = Pair{row, cand, cost};
        return;
    }
    std::size_t worst = first;
    for (std::size_t q = first; q < n_pairs_; ++q) {
        if (pairs_[q].cost > pairs_[worst].cost) worst = q;
    }
    if (cost < pairs_[worst].cost) pairs_[worst] = Pair{row, cand, cost};
}

bool Tracker::findCandidates(const FrameView& frame, std::size_t mi, int row, Vec2 anchor,
                             std::span<const MarkerObservation> out) {
    const MarkerDef& m = markers_[mi];
    const int ww = static_cast<int>(std::ceil(m.window_w * params_.reacquire_scale));
    const int wh = static_cast<int>(std::ceil(m.window_h * params_.reacquire_scale));
    const Vec2 expected = expected_[static_cast<std::size_t>(row)];
    float* const weights = scratch_weights_.data();
    int* const labels = scratch_labels_.data();
    const Rect r = centredWindow(anchor, ww, wh, frame.width, frame.height);
    if (r.empty()) return false;
    const ChromaKey key = keyFor(frame, m.color, r);
    const int rw = r.width();
    const int rh = r.height();
    // Key the window band by band, and only the bands where the (vectorised) kernel finds
    // mass: a blob pixel has weight >= kBlobThreshold, so a band with less mass than that
    // holds none, and its weights may as well be 0 (they are only compared with the
    // threshold). The rest of the face keys to 0 anyway; typically a few bands are keyed.
    const int bands = (rh + kBandRows - 1) / kBandRows;
    for (int band = 0; band < bands; ++band) {
        const Rect t{r.x0, r.y0 + band * kBandRows, r.x1,
                     std::min(r.y1, r.y0 + (band + 1) * kBandRows)};
        const bool live = kernels_->moments(frame, t, key).mass >= 0.5 * kBlobThreshold;
        noteRead(t);
        scratch_bands_[static_cast<std::size_t>(band)] = live ? 1 : 0;
        const std::ptrdiff_t first = static_cast<std::ptrdiff_t>(t.y0 - r.y0) * rw;
        const std::ptrdiff_t count = static_cast<std::ptrdiff_t>(t.height()) * rw;
        if (live) {
            keyWindow(frame, t, key, weights + first, rw);
            noteRead(t);
            // Labels are only read where the weight reaches the threshold.
            std::fill_n(labels + first, count, 0);
        } else {
            std::fill_n(weights + first, count, 0.0F);
        }
    }
    bool found = false;
    int label = 0;
    for (int py = 0; py < rh; ++py) {
        if (scratch_bands_[static_cast<std::size_t>(py / kBandRows)] == 0) continue;
        for (int start = py * rw; start < (py + 1) * rw; ++start) {
            if (weights[start] < kBlobThreshold || labels[start] != 0) continue;
            // Flood fill one 4-connected blob, accumulating its moments.
            ++label;
            double mass = 0.0, sx = 0.0, sy = 0.0;
            std::size_t top = 0;
            scratch_stack_[top++] = start;
            labels[start] = label;
            while (top > 0) {
                const int p = scratch_stack_[--top];
                const int px = p % rw;
                const int qy = p / rw;
                const double w = weights[p];
                mass += w;
                sx += w * (px + r.x0);
                sy += w * (qy + r.y0);
                const int nb[4] = {px > 0 ? p - 1 : -1, px + 1 < rw ? p + 1 : -1,
                                   qy > 0 ? p - rw : -1, qy + 1 < rh ? p + rw : -1};
                for (int q : nb) {
                    if (q < 0 || weights[q] < kBlobThreshold || labels[q] != 0) continue;
                    labels[q] = label;
                    scratch_stack_[top++] = q;
                }
            }
            if (mass < params_.min_mass) continue;
            const Vec2 c{static_cast<float>(sx / mass), static_cast<float>(sy / mass)};
            // A blob a tracked marker of the same colour sits on belongs to that marker (unless
            // that marker is searching too: then the assignment decides).
            bool claimed = false;
            for (std::size_t j = 0; j < markers_.size() && !claimed; ++j) {
                if (j == mi || out[j].lost || searched_[j] || markers_[j].color != m.color) continue;
                const float rad = std::max(
                    3.0F, 0.25F * static_cast<float>(std::min(markers_[j].window_w, markers_[j].window_h)));
                claimed = dist2(c, out[j].pos) < rad * rad;
            }
            if (claimed) continue;
            const int cand = addCandidate(c, static_cast<float>(mass), m.color);
            if (cand < 0) continue;
            addPair(row, cand, dist2(c, expected));
            found = true;
        }
    }
    return found;
}

// The assignment of least total cost, rows (searching markers) to columns (candidates, then one
// "unassigned" column per row), by the Hungarian method with potentials (Kuhn-Munkres in the
// O(rows^2 * cols) form). Written here because no library the box uses has one that works in
// preallocated memory (OpenCV's is internal; the per-frame path must not allocate). A few
// lost markers make it a few microseconds.
void Tracker::assign(MarkerColor color) {
    std::size_t rows = 0;
    for (std::size_t r = 0; r < n_search_; ++r) {
        if (markers_[static_cast<std::size_t>(search_[r])].color == color) {
            rows_of_color_[rows++] = static_cast<int>(r);
        }
    }
    if (rows == 0) return;
    std::size_t cands = 0;
    for (std::size_t c = 0; c < n_candidates_; ++c) {
        local_[c] = -1;
        if (candidates_[c].color != color) continue;
        global_[cands] = static_cast<int>(c);
        local_[c] = static_cast<int>(cands++);
    }
    const std::size_t cols = cands + rows;
    if (rows > static_cast<std::size_t>(kMaxAssign) || rows * cols > cost_.size()) {
        // More than the matrix holds (a global jump of a big layout): least cost first.
        std::sort(pairs_.begin(), pairs_.begin() + static_cast<std::ptrdiff_t>(n_pairs_),
                  [](const Pair& a, const Pair& b) { return a.cost < b.cost; });
        for (std::size_t c = 0; c < n_candidates_; ++c) used_[c] = 0;
        for (std::size_t q = 0; q < n_pairs_; ++q) {
            const Pair& pr = pairs_[q];
            const auto r = static_cast<std::size_t>(pr.row);
            if (markers_[static_cast<std::size_t>(search_[r])].color != color) continue;
            if (assigned_[r] >= 0 || used_[static_cast<std::size_t>(pr.cand)]) continue;
            assigned_[r] = pr.cand;
            used_[static_cast<std::size_t>(pr.cand)] = 1;
        }
        return;
    }
    // cost_[i * cols + j]: row i (local), column j (local candidate, then the dummies).
    for (std::size_t i = 0; i < rows; ++i) {
        double* const line = cost_.data() + i * cols;
        for (std::size_t j = 0; j < cands; ++j) line[j] = kForbidden;
        for (std::size_t j = cands; j < cols; ++j) line[j] = kUnassigned;
        row_local_[static_cast<std::size_t>(rows_of_color_[i])] = static_cast<int>(i);
    }
    for (std::size_t q = 0; q < n_pairs_; ++q) {
        const Pair& pr = pairs_[q];
        const auto r = static_cast<std::size_t>(pr.row);
        if (markers_[static_cast<std::size_t>(search_[r])].color != color) continue;
        const auto i = static_cast<std::size_t>(row_local_[r]);
        const auto j = static_cast<std::size_t>(local_[static_cast<std::size_t>(pr.cand)]);
        cost_[i * cols + j] = pr.cost;
    }
    // 1-based as in the textbook form: p_[j] is the row (1..rows) holding column j, 0 none.
    const auto a = [&](std::size_t i, std::size_t j) { return cost_[(i - 1) * cols + (j - 1)]; };
    std::fill_n(u_.begin(), rows + 1, 0.0);
    std::fill_n(v_.begin(), cols + 1, 0.0);
    std::fill_n(p_.begin(), cols + 1, 0);
    std::fill_n(way_.begin(), cols + 1, 0);
    for (std::size_t i = 1; i <= rows; ++i) {
        p_[0] = static_cast<int>(i);
        std::size_t j0 = 0;
        std::fill_n(minv_.begin(), cols + 1, INFINITY);
        std::fill_n(used_.begin(), cols + 1, 0);
        do {
            used_[j0] = 1;
            const auto i0 = static_cast<std::size_t>(p_[j0]);
            double delta = INFINITY;
            std::size_t j1 = 0;
            for (std::size_t j = 1; j <= cols; ++j) {
                if (used_[j]) continue;
                const double cur = a(i0, j) - u_[i0] - v_[j];
                if (cur < minv_[j]) {
                    minv_[j] = cur;
                    way_[j] = static_cast<int>(j0);
                }
                if (minv_[j] < delta) {
                    delta = minv_[j];
                    j1 = j;
                }
            }
            for (std::size_t j = 0; j <= cols; ++j) {
                if (used_[j]) {
                    u_[static_cast<std::size_t>(p_[j])] += delta;
                    v_[j] -= delta;
                } else {
                    minv_[j] -= delta;
                }
            }
            j0 = j1;
        } while (p_[j0] != 0);
        do {
            const auto j1 = static_cast<std::size_t>(way_[j0]);
            p_[j0] = p_[j1];
            j0 = j1;
        } while (j0 != 0);
    }
    for (std::size_t j = 1; j <= cands; ++j) {
        if (p_[j] == 0) continue;
        const std::size_t i = static_cast<std::size_t>(p_[j]) - 1;
        if (cost_[i * cols + (j - 1)] >= kForbidden) continue;
        assigned_[static_cast<std::size_t>(rows_of_color_[i])] = global_[j - 1];
    }
}

void Tracker::recover(const FrameView& frame, std::span<const Vec2> model,
                      std::span<MarkerObservation> out) {
    const std::size_t n = markers_.size();
    const bool have_model = model.size() == n;
    model_seen_ = have_model;
    const auto finite = [](Vec2 p) { return std::isfinite(p.x) && std::isfinite(p.y); };
    // Who searches: the lost, and tracked markers the model says their window missed.
    n_search_ = 0;
    for (std::size_t i = 0; i < n; ++i) {
        bool search = out[i].lost;
        if (!search && have_model && finite(model[i])) {
            const MarkerDef& m = markers_[i];
            const auto w = static_cast<float>(m.window_w);
            const auto h = static_cast<float>(m.window_h);
            // Its window was put where the model says the dot is not, or it sits on a dot
            // half a window or more from where the model puts it (a neighbour's, typically:
            // a chin marker that slid onto the lower lip's dot in a jaw drop).
            search = std::abs(motion_[i].x - model[i].x) > w ||
                     std::abs(motion_[i].y - model[i].y) > h ||
                     std::abs(out[i].pos.x - model[i].x) > 0.5F * w ||
                     std::abs(out[i].pos.y - model[i].y) > 0.5F * h;
            // One whose dot is in doubt (contested: a dot of its colour close by; or not
            // trusted: found away from its motion prediction) searches once it sits more than
            // kContestedReach of its dot's radii from the model: it may hold another's dot.
            if (!search && (contested_[i] != 0 || !trusted(i, out[i]))) {
                const float reach = kContestedReach * dotRadius(i);
                search = dist2(out[i].pos, model[i]) > reach * reach;
            }
        }
        searched_[i] = search ? 1 : 0;
        if (search) search_[n_search_++] = static_cast<int>(i);
    }
    // Whose dot is whose, by the model (or by the rest order if follow() left it for a model
    // that is not there), once the searches are settled.
    const bool check_order = have_model || !order_checked_;
    if (n_search_ == 0) {
        if (check_order) restoreOrder(out, model);
        return;
    }
    // Where each should be. The median shift of all tracked markers is the last resort, taken
    // only when a marker has neither a model prediction nor a tracked neighbour.
    bool have_shift = false;
    Vec2 shift{};
    for (std::size_t r = 0; r < n_search_; ++r) {
        const auto i = static_cast<std::size_t>(search_[r]);
        if (have_model && finite(model[i])) {
            expected_[r] = model[i];
            continue;
        }
        if (!have_shift) {
            std::size_t k = 0;
            for (std::size_t j = 0; j < n; ++j) {
                if (out[j].lost) continue;
                scratch_dx_[k] = out[j].pos.x - reference_[j].x;
                scratch_dy_[k] = out[j].pos.y - reference_[j].y;
                ++k;
            }
            shift = k > 0 ? Vec2{median(scratch_dx_, k), median(scratch_dy_, k)} : Vec2{};
            have_shift = true;
        }
        expected_[r] = neighbourExpectation(i, out, shift);
    }
    // Candidates: blobs around the expectation; a lost marker with none there looks around
    // where it was last seen, a tracked one that searches also around where it is now (so its
    // own dot competes in the assignment).
    n_candidates_ = 0;
    n_pairs_ = 0;
    for (std::size_t r = 0; r < n_search_; ++r) {
        const auto i = static_cast<std::size_t>(search_[r]);
        const int row = static_cast<int>(r);
        assigned_[r] = -1;
        const bool split = splitFromNeighbour(frame, i, row, model, out);
        const bool found = findCandidates(frame, i, row, expected_[r], out) || split;
        const MarkerDef& m = markers_[i];
        const float ww = std::ceil(static_cast<float>(m.window_w) * params_.reacquire_scale);
        const Vec2 here = out[i].lost ? state_[i].p0 : out[i].pos;
        const bool far = dist2(expected_[r], here) >= 0.25F * ww * ww;
        if ((!found || !out[i].lost) && far) findCandidates(frame, i, row, here, out);
    }
    assign(MarkerColor::Blue);
    assign(MarkerColor::Green);
    for (std::size_t r = 0; r < n_search_; ++r) {
        const auto i = static_cast<std::size_t>(search_[r]);
        const int c = assigned_[r];
        if (c < 0) {
            if (!out[i].lost) dropMarker(i, out);  // its dot went to a better claim
            continue;
        }
        const Candidate& cand = candidates_[static_cast<std::size_t>(c)];
        Vec2 best = cand.pos;
        if (!out[i].lost && dist2(best, out[i].pos) < kSameBlob2) continue;  // kept its dot
        // Refine with the window of normal tracking (the dot-sized one once the dot is known)
        // so the position matches it; not half of two touching dots (the window holds both).
        Vec2 refined = best;
        float mass = cand.mass;
        const int passes = params_.adaptive_windows ? 2 : 1;
        if (!cand.split && centreOfMass(frame, markers_[i], best, fineWidth(i), fineHeight(i),
                                        passes, refined, mass)) {
            best = refined;
        }
        const State old = state_[i];  // the dot's size did not change
        state_[i] = State{best, best, best, 1, 0, true};
        state_[i].dot_mass = old.dot_mass;
        state_[i].dot_ref = old.dot_ref;
        out[i] = MarkerObservation{best, mass, false};
    }
    if (check_order) restoreOrder(out, model);
}

}  // namespace facebox
