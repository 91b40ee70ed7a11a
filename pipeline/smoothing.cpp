// Moving average, One Euro and pass-through smoothing of marker positions (see smoothing.hpp).
#include "pipeline/smoothing.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace facebox {

MovingAverage::MovingAverage(int samples, std::size_t count)
    : samples_(std::max(samples, 1)),
      count_(count),
      ring_(static_cast<std::size_t>(samples_) * count) {}

void MovingAverage::reset() {
    filled_ = 0;
    next_ = 0;
}

void MovingAverage::apply(std::span<const Vec2> in, std::span<Vec2> out) {
    const std::size_t n = std::min({count_, in.size(), out.size()});
    Vec2* slot = ring_.data() + static_cast<std::size_t>(next_) * count_;
    // Slots [0, filled_) are valid: the ring fills from slot 0, so before it wraps the frames
    // seen so far are exactly the first filled_ slots (the thesis' partial start window).
    filled_ = std::min(filled_ + 1, samples_);
    next_ = (next_ + 1) % samples_;
    const double inv = 1.0 / filled_;
    for (std::size_t i = 0; i < n; ++i) {
        slot[i] = in[i];  // before writing out[i], so in and out may alias
        double sx = 0.0;
        double sy = 0.0;
        for (int s = 0; s < filled_; ++s) {
            const Vec2& p = ring_[static_cast<std::size_t>(s) * count_ + i];
            sx += p.x;
            sy += p.y;
        }
        out[i] = {static_cast<float>(sx * inv), static_cast<float>(sy * inv)};
    }
}

OneEuro::OneEuro(double min_cutoff_hz, double beta, double d_cutoff_hz, std::size_t count)
    : min_cutoff_(min_cutoff_hz), beta_(beta), d_cutoff_(d_cutoff_hz), state_(2 * count) {}

void OneEuro::reset() {
    primed_ = false;
}

namespace {

// Smoothing factor of an exponential low-pass with the given cutoff at sampling interval dt.
double alpha(double cutoff_hz, double dt) {
    const double tau = 1.0 / (2.0 * std::numbers::pi * cutoff_hz);
    return 1.0 / (1.0 + tau / dt);
}

}  // namespace

void OneEuro::apply(std::span<const Vec2> in, std::int64_t timestamp_ns, std::span<Vec2> out) {
    const std::size_t n = std::min({state_.size() / 2, in.size(), out.size()});
    const double dt = 1e-9 * static_cast<double>(timestamp_ns - last_ns_);
    if (primed_ && dt <= 0.0) {
        // A repeated or out-of-order timestamp carries no time to filter over.
        for (std::size_t i = 0; i < n; ++i) {
            out[i] = {static_cast<float>(state_[2 * i].x), static_cast<float>(state_[2 * i + 1].x)};
        }
        return;
    }
    const double a_d = primed_ ? alpha(d_cutoff_, dt) : 0.0;
    for (std::size_t i = 0; i < n; ++i) {
        const double raw[2] = {in[i].x, in[i].y};
        double filtered[2];
        for (int c = 0; c < 2; ++c) {
            Axis& s = state_[2 * i + c];
            if (!primed_) {
                s = {raw[c], 0.0};
            } else {
                s.dx += a_d * ((raw[c] - s.x) / dt - s.dx);
                const double cutoff = min_cutoff_ + beta_ * std::abs(s.dx);
                s.x += alpha(cutoff, dt) * (raw[c] - s.x);
            }
            filtered[c] = s.x;
        }
        out[i] = {static_cast<float>(filtered[0]), static_cast<float>(filtered[1])};
    }
    primed_ = true;
    last_ns_ = timestamp_ns;
}

Smoother::Smoother(const SmoothingParams& params, std::size_t count)
    : filter_(params.filter),
      average_(params.samples, count),
      one_euro_(params.min_cutoff_hz, params.beta, params.d_cutoff_hz, count) {}

void Smoother::reset() {
    average_.reset();
    one_euro_.reset();
}

void Smoother::apply(std::span<const Vec2> in, std::int64_t timestamp_ns, std::span<Vec2> out) {
    switch (filter_) {
        case SmoothingFilter::MovingAverage:
            average_.apply(in, out);
            return;
        case SmoothingFilter::OneEuro:
            one_euro_.apply(in, timestamp_ns, out);
            return;
        case SmoothingFilter::None:
            break;
    }
    const std::size_t n = std::min(in.size(), out.size());
    if (in.data() != out.data()) std::copy_n(in.begin(), n, out.begin());
}

}  // namespace facebox
