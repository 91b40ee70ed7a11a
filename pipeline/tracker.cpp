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
#include <stdexcept>

namespace facebox {
namespace {

constexpr float kBlobThreshold = 0.25F;  // keyed weight that makes a pixel part of a blob
constexpr float kRecentre = 0.5F;        // px: a smaller shift needs no second pass
constexpr float kMerge2 = 4.0F;          // px^2: same-colour markers this close share a dot
// Re-acquisition keys its window in bands of this many rows: the kernel is most efficient on
// whole rows, and a dot (about 10 px) then makes only 2 or 3 bands worth keying. (callgrind:
// 40 % fewer instructions than 16x16-px tiles, whose many small kernel calls cost more than
// the pixels they save.)
constexpr int kBandRows = 8;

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
    by_x_.resize(markers_.size());
    for (std::size_t i = 0; i < by_x_.size(); ++i) by_x_[i] = static_cast<int>(i);
    merge_pairs_.resize(markers_.size());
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
    const MomentsKernel moments = kernels_->moments;
    const std::size_t n = markers_.size();
    const auto windowAt = [&](Vec2 c, const MarkerDef& m) {
        return centredWindow(c, m.window_w, m.window_h, frame.width, frame.height);
    };
    // Pass 1: every marker that was tracked last frame follows its prediction.
    for (std::size_t i = 0; i < n; ++i) {
        State& s = state_[i];
        const MarkerDef& m = markers_[i];
        if (!s.tracked) {
            ++s.lost_frames;
            out[i] = MarkerObservation{s.p0, 0.0F, true};
            continue;
        }
        const ChromaKey& key = keys_[m.color == MarkerColor::Blue ? 0 : 1];
        Vec2 c = predict(s);
        float mass = 0.0F;
        bool found = false;
        Rect r = windowAt(c, m);
        for (int it = 0; it < params_.iterations; ++it) {
            if (r.empty()) break;
            const WindowMoments wm = moments(frame, r, key);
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
            const Rect again = windowAt(c, m);
            if (sameRect(again, r)) break;
            r = again;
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
            out[i] = MarkerObservation{s.p0, mass, true};
        }
    }
    dropMergedMarkers(out);
    // Pass 2: lost markers look for their dot where the layout says it should be, given how
    // the tracked ones have moved. That median only changes when a re-acquisition adds a
    // marker to the tracked set, so it is computed again only then.
    bool stale = true;
    Vec2 shift{};
    for (std::size_t i = 0; i < n; ++i) {
        if (!out[i].lost) continue;
        if (stale) {
            std::size_t k = 0;
            for (std::size_t j = 0; j < n; ++j) {
                if (out[j].lost) continue;
                scratch_dx_[k] = out[j].pos.x - reference_[j].x;
                scratch_dy_[k] = out[j].pos.y - reference_[j].y;
                ++k;
            }
            shift = k > 0 ? Vec2{median(scratch_dx_, k), median(scratch_dy_, k)} : Vec2{};
            stale = false;
        }
        if (reacquire(frame, i, out, shift)) stale = true;
    }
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
void Tracker::dropMergedMarkers(std::span<MarkerObservation> out) {
    const std::size_t n = markers_.size();
    // A non-finite position (a centroid of zero mass, possible only with min_mass = 0) has no
    // place in an order, and the plain loop below treats it as close to everything.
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

bool Tracker::reacquire(const FrameView& frame, std::size_t mi, std::span<MarkerObservation> out,
                        Vec2 shift) {
    const MarkerDef& m = markers_[mi];
    State& s = state_[mi];
    const Vec2 expected = reference_[mi] + shift;

    const int ww = static_cast<int>(std::ceil(m.window_w * params_.reacquire_scale));
    const int wh = static_cast<int>(std::ceil(m.window_h * params_.reacquire_scale));
    const ChromaKey& key = keys_[m.color == MarkerColor::Blue ? 0 : 1];
    // Search around the expectation first, then around where the marker was last seen.
    const Vec2 anchors[2] = {expected, s.p0};
    const int n_anchors = dist2(expected, s.p0) < 0.25F * static_cast<float>(ww * ww) ? 1 : 2;
    float* const weights = scratch_weights_.data();
    int* const labels = scratch_labels_.data();
    for (int a = 0; a < n_anchors; ++a) {
        const Rect r = centredWindow(anchors[a], ww, wh, frame.width, frame.height);
        if (r.empty()) continue;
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
            scratch_bands_[static_cast<std::size_t>(band)] = live ? 1 : 0;
            const std::ptrdiff_t first = static_cast<std::ptrdiff_t>(t.y0 - r.y0) * rw;
            const std::ptrdiff_t count = static_cast<std::ptrdiff_t>(t.height()) * rw;
            if (live) {
                keyWindow(frame, t, key, weights + first, rw);
                // Labels are only read where the weight reaches the threshold.
                std::fill_n(labels + first, count, 0);
            } else {
                std::fill_n(weights + first, count, 0.0F);
            }
        }
        float best_d2 = INFINITY;
        Vec2 best{};
        int label = 0;
        // Blobs in row-major order of their first pixel, as a scan of the whole window finds
        // them, skipping the bands that hold none.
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
                // A blob a tracked marker of the same colour sits on belongs to that marker.
                bool claimed = false;
                for (std::size_t j = 0; j < markers_.size() && !claimed; ++j) {
                    if (j == mi || out[j].lost || markers_[j].color != m.color) continue;
                    const float rad =
                        std::max(3.0F, 0.25F * static_cast<float>(std::min(markers_[j].window_w,
                                                                           markers_[j].window_h)));
                    claimed = dist2(c, out[j].pos) < rad * rad;
                }
                if (claimed) continue;
                const float d2 = dist2(c, anchors[a]);
                if (d2 < best_d2) {
                    best_d2 = d2;
                    best = c;
                }
            }
        }
        if (best_d2 == INFINITY) continue;
        // Refine with the ordinary window so the position matches normal tracking.
        const Rect fine = centredWindow(best, m.window_w, m.window_h, frame.width, frame.height);
        const WindowMoments wm = kernels_->moments(frame, fine, key);
        if (wm.mass >= params_.min_mass) {
            best = Vec2{static_cast<float>(wm.sum_x / wm.mass), static_cast<float>(wm.sum_y / wm.mass)};
        }
        s = State{best, best, best, 1, 0, true};
        out[mi] = MarkerObservation{best, static_cast<float>(wm.mass), false};
        return true;
    }
    return false;
}

}  // namespace facebox
