// Marker tracker: prediction, windowed centre of mass, lost flag, re-acquisition.
#include "pipeline/tracker.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace facebox {
namespace {

constexpr float kBlobThreshold = 0.25F;  // keyed weight that makes a pixel part of a blob
constexpr float kRecentre = 0.5F;        // px: a smaller shift needs no second pass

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
    // Pass 1: every marker that was tracked last frame follows its prediction.
    for (std::size_t i = 0; i < markers_.size(); ++i) {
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
        for (int it = 0; it < params_.iterations; ++it) {
            const Rect r = centredWindow(c, m.window_w, m.window_h, frame.width, frame.height);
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
    // Two markers of one colour on the same dot: the one farther from where the layout
    // expects it has jumped onto its neighbour and is lost.
    const float merge2 = 4.0F;
    for (std::size_t i = 0; i < markers_.size(); ++i) {
        if (out[i].lost) continue;
        for (std::size_t j = i + 1; j < markers_.size(); ++j) {
            if (out[j].lost || markers_[j].color != markers_[i].color) continue;
            if (dist2(out[i].pos, out[j].pos) > merge2) continue;
            const bool drop_i =
                dist2(out[i].pos, reference_[i]) > dist2(out[j].pos, reference_[j]);
            const std::size_t k = drop_i ? i : j;
            State& s = state_[k];
            s.p0 = s.p1;  // back to the last position before the jump
            s.tracked = false;
            s.history = 1;
            s.lost_frames = 1;
            out[k] = MarkerObservation{s.p0, 0.0F, true};
            if (drop_i) break;
        }
    }
    // Pass 2: lost markers look for their dot where the layout says it should be.
    bool any_lost = false;
    for (std::size_t i = 0; i < markers_.size(); ++i) any_lost = any_lost || out[i].lost;
    if (!any_lost) return;
    for (std::size_t i = 0; i < markers_.size(); ++i) {
        if (out[i].lost) reacquire(frame, i, out);
    }
}

bool Tracker::reacquire(const FrameView& frame, std::size_t mi,
                        std::span<MarkerObservation> out) {
    const MarkerDef& m = markers_[mi];
    State& s = state_[mi];
    // How the face has moved since the reference: median offset of the tracked markers.
    std::size_t n = 0;
    for (std::size_t i = 0; i < markers_.size(); ++i) {
        if (out[i].lost) continue;
        scratch_dx_[n] = out[i].pos.x - reference_[i].x;
        scratch_dy_[n] = out[i].pos.y - reference_[i].y;
        ++n;
    }
    Vec2 expected = reference_[mi];
    if (n > 0) expected = expected + Vec2{median(scratch_dx_, n), median(scratch_dy_, n)};

    const int ww = static_cast<int>(std::ceil(m.window_w * params_.reacquire_scale));
    const int wh = static_cast<int>(std::ceil(m.window_h * params_.reacquire_scale));
    const ChromaKey& key = keys_[m.color == MarkerColor::Blue ? 0 : 1];
    // Search around the expectation first, then around where the marker was last seen.
    const Vec2 anchors[2] = {expected, s.p0};
    const int n_anchors = dist2(expected, s.p0) < 0.25F * static_cast<float>(ww * ww) ? 1 : 2;
    for (int a = 0; a < n_anchors; ++a) {
        const Rect r = centredWindow(anchors[a], ww, wh, frame.width, frame.height);
        if (r.empty()) continue;
        const int rw = r.width();
        const int rh = r.height();
        keyWindow(frame, r, key, scratch_weights_.data(), rw);
        std::fill_n(scratch_labels_.begin(), static_cast<std::size_t>(rw) * rh, 0);
        float best_d2 = INFINITY;
        Vec2 best{};
        int label = 0;
        for (int start = 0; start < rw * rh; ++start) {
            if (scratch_labels_[start] != 0 || scratch_weights_[start] < kBlobThreshold) continue;
            // Flood fill one 4-connected blob, accumulating its moments.
            ++label;
            double mass = 0.0, sx = 0.0, sy = 0.0;
            std::size_t top = 0;
            scratch_stack_[top++] = start;
            scratch_labels_[start] = label;
            while (top > 0) {
                const int p = scratch_stack_[--top];
                const int px = p % rw;
                const int py = p / rw;
                const double w = scratch_weights_[p];
                mass += w;
                sx += w * (px + r.x0);
                sy += w * (py + r.y0);
                const int nb[4] = {px > 0 ? p - 1 : -1, px + 1 < rw ? p + 1 : -1,
                                   py > 0 ? p - rw : -1, py + 1 < rh ? p + rw : -1};
                for (int q : nb) {
                    if (q < 0 || scratch_labels_[q] != 0 || scratch_weights_[q] < kBlobThreshold)
                        continue;
                    scratch_labels_[q] = label;
                    scratch_stack_[top++] = q;
                }
            }
            if (mass < params_.min_mass) continue;
            const Vec2 c{static_cast<float>(sx / mass), static_cast<float>(sy / mass)};
            // A blob a tracked marker of the same colour sits on belongs to that marker.
            bool claimed = false;
            for (std::size_t j = 0; j < markers_.size() && !claimed; ++j) {
                if (j == mi || out[j].lost || markers_[j].color != m.color) continue;
                const float rad = std::max(3.0F, 0.25F * static_cast<float>(std::min(
                                                             markers_[j].window_w, markers_[j].window_h)));
                claimed = dist2(c, out[j].pos) < rad * rad;
            }
            if (claimed) continue;
            const float d2 = dist2(c, anchors[a]);
            if (d2 < best_d2) {
                best_d2 = d2;
                best = c;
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
