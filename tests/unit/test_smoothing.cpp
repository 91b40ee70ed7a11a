// Moving average (partial start window, wrap, lag), One Euro (rest, motion, timestamps) and
// the Smoother dispatch.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include "pipeline/smoothing.hpp"

namespace facebox {
namespace {

constexpr std::int64_t kFrameNs = 16'666'667;  // 60 Hz

Vec2 averageOnce(MovingAverage& f, Vec2 in) {
    Vec2 out;
    f.apply(std::span(&in, 1), std::span(&out, 1));
    return out;
}

TEST(MovingAverageTest, PartialWindowAveragesTheFramesSeen) {
    MovingAverage f(4, 1);
    const float xs[] = {1, 2, 4, 8, 16, 32};
    const float expected[] = {1.0F, 1.5F, 7.0F / 3.0F, 15.0F / 4.0F, 30.0F / 4.0F, 60.0F / 4.0F};
    for (int k = 0; k < 6; ++k) {
        const Vec2 out = averageOnce(f, {xs[k], -2.0F * xs[k]});
        EXPECT_FLOAT_EQ(out.x, expected[k]) << "frame " << k;
        EXPECT_FLOAT_EQ(out.y, -2.0F * expected[k]) << "frame " << k;
    }
}

TEST(MovingAverageTest, CircularBufferWrapsAndAveragesTheLastSamples) {
    MovingAverage f(3, 2);
    std::vector<float> history;
    for (int k = 0; k < 20; ++k) {
        const auto v = static_cast<float>((k * 7) % 11);  // not monotone
        history.push_back(v);
        const Vec2 in[2] = {{v, 0.0F}, {0.0F, 10.0F * v}};
        Vec2 out[2];
        f.apply(in, out);
        const std::size_t first = history.size() > 3 ? history.size() - 3 : 0;
        double sum = 0.0;
        for (std::size_t i = first; i < history.size(); ++i) sum += history[i];
        const double mean = sum / static_cast<double>(history.size() - first);
        EXPECT_NEAR(out[0].x, mean, 1e-5) << "frame " << k;
        EXPECT_EQ(out[0].y, 0.0F);
        EXPECT_EQ(out[1].x, 0.0F);
        EXPECT_NEAR(out[1].y, 10.0 * mean, 1e-4) << "frame " << k;
    }
}

TEST(MovingAverageTest, LagOnARampIsHalfTheWindow) {
    for (int samples : {1, 2, 4, 7}) {
        MovingAverage f(samples, 1);
        for (int k = 0; k < 30; ++k) {
            const Vec2 out = averageOnce(f, {static_cast<float>(k), 0.0F});
            if (k >= samples - 1) {
                EXPECT_FLOAT_EQ(static_cast<float>(k) - out.x, 0.5F * (samples - 1)) << samples;
            }
        }
    }
}

TEST(MovingAverageTest, ResetRestartsThePartialWindowAndInPlaceWorks) {
    MovingAverage f(4, 1);
    for (int k = 0; k < 6; ++k) averageOnce(f, {100.0F, 100.0F});
    f.reset();
    Vec2 p{2.0F, 4.0F};
    f.apply(std::span(&p, 1), std::span(&p, 1));  // in place
    EXPECT_EQ(p.x, 2.0F);
    EXPECT_EQ(p.y, 4.0F);
    EXPECT_FLOAT_EQ(averageOnce(f, {4.0F, 0.0F}).x, 3.0F);
}

std::vector<double> runOneEuro(OneEuro& f, const std::vector<double>& xs,
                               const std::vector<std::int64_t>& ts) {
    std::vector<double> out;
    for (std::size_t k = 0; k < xs.size(); ++k) {
        const Vec2 in{static_cast<float>(xs[k]), 0.0F};
        Vec2 o;
        f.apply(std::span(&in, 1), ts[k], std::span(&o, 1));
        out.push_back(o.x);
    }
    return out;
}

double variance(const std::vector<double>& v, std::size_t from) {
    double mean = 0.0;
    for (std::size_t i = from; i < v.size(); ++i) mean += v[i];
    mean /= static_cast<double>(v.size() - from);
    double var = 0.0;
    for (std::size_t i = from; i < v.size(); ++i) var += (v[i] - mean) * (v[i] - mean);
    return var / static_cast<double>(v.size() - from);
}

TEST(OneEuroTest, FirstSamplePassesThrough) {
    OneEuro f(1.0, 0.01, 1.0, 2);
    const Vec2 in[2] = {{10.5F, -3.0F}, {200.0F, 7.25F}};
    Vec2 out[2];
    f.apply(in, 123'456'789, out);
    EXPECT_EQ(out[0].x, 10.5F);
    EXPECT_EQ(out[0].y, -3.0F);
    EXPECT_EQ(out[1].x, 200.0F);
    EXPECT_EQ(out[1].y, 7.25F);
}

TEST(OneEuroTest, CalmsANoisyMarkerAtRest) {
    std::mt19937 rng(1);
    std::normal_distribution<double> noise(0.0, 0.5);
    std::vector<double> xs;
    std::vector<std::int64_t> ts;
    for (int k = 0; k < 1200; ++k) {
        xs.push_back(320.0 + noise(rng));
        ts.push_back(k * kFrameNs);
    }
    OneEuro f(1.0, 0.01, 1.0, 1);
    const std::vector<double> out = runOneEuro(f, xs, ts);
    EXPECT_LT(variance(out, 120), 0.1 * variance(xs, 120));
}

// Steady-state lag behind a ramp of `speed` px/s sampled at 60 Hz.
double rampLag(double beta, double speed) {
    std::vector<double> xs;
    std::vector<std::int64_t> ts;
    for (int k = 0; k < 600; ++k) {
        ts.push_back(k * kFrameNs);
        xs.push_back(speed * 1e-9 * static_cast<double>(ts.back()));
    }
    OneEuro f(1.0, beta, 1.0, 1);
    const std::vector<double> out = runOneEuro(f, xs, ts);
    return xs.back() - out.back();
}

TEST(OneEuroTest, LagsLittleInMotionWithBeta) {
    const double speed = 300.0;  // px/s, a fast jaw
    const double still = rampLag(0.0, speed);
    const double adaptive = rampLag(0.05, speed);
    // beta = 0 is a plain exponential low-pass: lag = speed / (2 pi min_cutoff) exactly.
    EXPECT_NEAR(still, speed / (2.0 * std::numbers::pi), 0.05);
    EXPECT_LT(adaptive, 5.0);
    EXPECT_LT(adaptive, still / 8.0);
}

TEST(OneEuroTest, IsDrivenByTimestampsNotFrameCounts) {
    // A ramp in time sampled at irregular intervals: the lag stays speed * tau whatever the
    // intervals, which a per-frame filter would not do.
    std::mt19937 rng(2);
    std::uniform_int_distribution<std::int64_t> interval(5'000'000, 40'000'000);
    const double speed = 120.0;
    std::vector<double> xs;
    std::vector<std::int64_t> ts{1'000'000'000};
    for (int k = 0; k < 400; ++k) {
        if (k > 0) ts.push_back(ts.back() + interval(rng));
        xs.push_back(speed * 1e-9 * static_cast<double>(ts.back() - ts.front()));
    }
    OneEuro f(2.0, 0.0, 1.0, 1);
    const std::vector<double> out = runOneEuro(f, xs, ts);
    const double tau = 1.0 / (2.0 * std::numbers::pi * 2.0);
    for (std::size_t k = 300; k < xs.size(); ++k) {
        EXPECT_NEAR(xs[k] - out[k], speed * tau, 1e-3) << "frame " << k;
    }
}

TEST(OneEuroTest, LongerIntervalMovesFurtherTowardsAStep) {
    auto afterStep = [](std::int64_t dt_ns) {
        OneEuro f(1.0, 0.0, 1.0, 1);
        return runOneEuro(f, {0.0, 10.0}, {0, dt_ns})[1];
    };
    const double slow = afterStep(kFrameNs * 4);
    const double fast = afterStep(kFrameNs / 2);
    EXPECT_GT(slow, fast);
    const double tau = 1.0 / (2.0 * std::numbers::pi);
    EXPECT_NEAR(fast, 10.0 / (1.0 + tau / (1e-9 * kFrameNs / 2)), 1e-5);
}

TEST(OneEuroTest, NonIncreasingTimestampRepeatsTheLastOutput) {
    OneEuro f(1.0, 0.01, 1.0, 1);
    const std::vector<double> out = runOneEuro(f, {0.0, 10.0, 50.0, 80.0, 20.0},
                                               {0, kFrameNs, kFrameNs, kFrameNs - 5, 2 * kFrameNs});
    EXPECT_EQ(out[2], out[1]);
    EXPECT_EQ(out[3], out[1]);
    EXPECT_GT(out[4], out[1]);  // and it carries on from there
    EXPECT_LT(out[4], 20.0);
}

TEST(OneEuroTest, ResetPassesTheNextSampleThrough) {
    OneEuro f(1.0, 0.01, 1.0, 1);
    runOneEuro(f, {0.0, 0.0, 0.0}, {0, kFrameNs, 2 * kFrameNs});
    f.reset();
    EXPECT_EQ(runOneEuro(f, {42.0}, {0})[0], 42.0);  // timestamps may restart too
}

TEST(SmootherTest, DispatchesToTheConfiguredFilter) {
    const Vec2 a[2] = {{1.0F, 2.0F}, {3.0F, 4.0F}};
    const Vec2 b[2] = {{3.0F, 6.0F}, {5.0F, 0.0F}};
    Vec2 out[2];

    SmoothingParams none;
    none.filter = SmoothingFilter::None;
    Smoother pass(none, 2);
    pass.apply(a, 0, out);
    pass.apply(b, kFrameNs, out);
    EXPECT_EQ(out[0].x, 3.0F);
    EXPECT_EQ(out[1].y, 0.0F);

    SmoothingParams avg;
    avg.filter = SmoothingFilter::MovingAverage;
    avg.samples = 2;
    Smoother mean(avg, 2);
    mean.apply(a, 0, out);
    mean.apply(b, kFrameNs, out);
    EXPECT_EQ(out[0].x, 2.0F);
    EXPECT_EQ(out[0].y, 4.0F);
    EXPECT_EQ(out[1].x, 4.0F);
    EXPECT_EQ(out[1].y, 2.0F);
    mean.reset();
    mean.apply(b, 0, out);
    EXPECT_EQ(out[0].x, 3.0F);

    SmoothingParams euro;
    euro.filter = SmoothingFilter::OneEuro;
    Smoother smoother(euro, 2);
    OneEuro direct(euro.min_cutoff_hz, euro.beta, euro.d_cutoff_hz, 2);
    Vec2 expected[2];
    std::int64_t t = 0;
    for (const auto* in : {a, b, a}) {
        t += kFrameNs;
        smoother.apply(std::span(in, 2), t, out);
        direct.apply(std::span(in, 2), t, expected);
        EXPECT_EQ(out[0].x, expected[0].x);
        EXPECT_EQ(out[1].y, expected[1].y);
    }
    EXPECT_NE(out[0].x, a[0].x);  // really filtered
}

}  // namespace
}  // namespace facebox
