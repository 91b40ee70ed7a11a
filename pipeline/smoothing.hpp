// Smoothing of tracked marker positions (thesis 3.4 and 4.4), a low-pass filter against the
// shake of the tracker and of the helmet.
//
//  - MovingAverage: mean of the last `samples` positions per marker, kept in a circular
//    buffer; for the first samples-1 frames only the frames seen so far are averaged (the
//    thesis' partial start window). Lag: (samples - 1) / 2 frames.
//  - OneEuro (Casiez, Roussel, Vogel, CHI 2012): an exponential low-pass whose cutoff rises
//    with the marker's speed, driven by frame timestamps, so it is calm at rest and lags
//    little in fast motion.
//  - None: positions pass through.
//
// All state is sized at construction; apply() allocates nothing.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "pipeline/layout.hpp"
#include "pipeline/types.hpp"

namespace facebox {

class MovingAverage {
public:
    MovingAverage(int samples, std::size_t count);
    void reset();
    void apply(std::span<const Vec2> in, std::span<Vec2> out);

private:
    int samples_;
    std::size_t count_;
    int filled_ = 0;
    int next_ = 0;
    std::vector<Vec2> ring_;  // samples_ x count_
};

class OneEuro {
public:
    OneEuro(double min_cutoff_hz, double beta, double d_cutoff_hz, std::size_t count);
    void reset();
    void apply(std::span<const Vec2> in, std::int64_t timestamp_ns, std::span<Vec2> out);

private:
    struct Axis {
        double x = 0.0;   // filtered value
        double dx = 0.0;  // filtered derivative
    };
    double min_cutoff_, beta_, d_cutoff_;
    bool primed_ = false;
    std::int64_t last_ns_ = 0;
    std::vector<Axis> state_;  // 2 per marker
};

// The configured filter behind one interface.
class Smoother {
public:
    Smoother(const SmoothingParams& params, std::size_t count);
    void reset();
    void apply(std::span<const Vec2> in, std::int64_t timestamp_ns, std::span<Vec2> out);

private:
    SmoothingFilter filter_;
    MovingAverage average_;
    OneEuro one_euro_;
};

}  // namespace facebox
