// Micro-benchmark of the eye measurement (pipeline/eyes.hpp): both eyes of one frame per
// iteration, two EyeMeasurer::measure() calls on the built-in synth's moving eyes at 1280x720
// (32 frames around a blink: saccades, an eye closing and opening), in windows of 120 x 64 px
// (about 1.4 eye widths by 2 eye heights). The target (issue 13) is 25 us for both eyes.
//
//  - Eyes/both/1280x720/<cache>: <cache> as in bench_tracker.cpp: "cold" evicts each frame
//    first (what a camera delivers), "cached" cycles them as they are.
//  - SynthRender/eyes_moving/1280x720: the built-in synth's frame with moving eyes (what the
//    demo camera renders live); CPU time per frame.
//
// Time is the steady clock around the two calls (manual time), with p50_us and p99_us.
// Measured (this 2-core VM, loaded): a cold frame costs about 10 us more than a cached one,
// the ~400 cache lines of the two windows; software prefetch of the windows did not change it.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "bench/scene.hpp"
#include "hal/synth/session.hpp"
#include "pipeline/eyes.hpp"

namespace facebox::bench {
namespace {

struct EyeScene {
    int width = 1280;
    int height = 720;
    Rect windows[2];
    std::vector<std::vector<std::uint8_t>> pixels;

    EyeScene() {
        Layout l;
        l.regions = {"face"};
        l.markers = {{"a", MarkerColor::Blue, {600.0F, 560.0F}, 24, 24, 0},
                     {"b", MarkerColor::Green, {700.0F, 560.0F}, 24, 24, 0}};
        l.groups = {{"wiggle", 0}};
        l.blendshapes = {{"jawOpen", 0, {1.0F}}, {"jawLeft", 0, {0.0F, 1.0F}}};
        SynthOptions o;
        o.width = width;
        o.height = height;
        o.performance_frames = 300;
        SynthSession session(l, o);
        for (int side = 0; side < 2; ++side) {
            const Vec2 c = session.eyeTruthOf(static_cast<synth::EyeSide>(side), {}).pupil;
            windows[side] = centredWindow(c, 120, 64, width, height);
        }
        int first = session.schedule().performance_start;
        for (const synth::BlinkEvent& b : session.blinks()) {
            if (b.first >= first + 5 && b.peak >= 0.99F) {  // a full blink
                first = b.first - 5;
                break;
            }
        }
        first = std::min(first, session.frameCount() - 32);
        for (int f = 0; f < 32; ++f) {
            pixels.emplace_back(static_cast<std::size_t>(width) * height * 2);
            session.render(first + f, pixels.back());
        }
    }
    [[nodiscard]] FrameView frame(std::int64_t tick) const {
        FrameView v;
        v.format = PixelFormat::Yuyv;
        v.width = width;
        v.height = height;
        v.plane[0] =
            pixels[static_cast<std::size_t>(tick % static_cast<std::int64_t>(pixels.size()))]
                .data();
        v.stride[0] = width * 2;
        v.sequence = static_cast<std::uint64_t>(tick);
        return v;
    }
};

const EyeScene& eyeScene() {
    static const EyeScene s;
    return s;
}

void BM_Eyes(benchmark::State& state, CacheMode mode) {
    const EyeScene& s = eyeScene();
    EyeMeasurer left;
    EyeMeasurer right;
    std::int64_t tick = 0;
    for (; tick < 32; ++tick) {
        left.measure(s.frame(tick), s.windows[0]);
        right.measure(s.frame(tick), s.windows[1]);
    }
    FrameTimes times(state);
    std::int64_t found = 0;
    for (auto _ : state) {
        const FrameView f = s.frame(tick++);
        if (mode == CacheMode::Cold) evictFrame(f);
        const std::int64_t t0 = steadyNs();
        const EyeObservation a = left.measure(f, s.windows[0]);
        const EyeObservation b = right.measure(f, s.windows[1]);
        times.add(state, steadyNs() - t0);
        benchmark::DoNotOptimize(a);
        benchmark::DoNotOptimize(b);
        found += (a.found ? 1 : 0) + (b.found ? 1 : 0);
    }
    times.report(state);
    state.counters["found"] =
        benchmark::Counter(static_cast<double>(found) / 2.0 /
                           static_cast<double>(std::max<std::int64_t>(1, state.iterations())));
}

// The demo camera renders live (30 fps on a Raspberry Pi): a frame of the built-in synth with
// its eyes moving (the two eye boxes re-composited per frame, 1.1 % of the picture).
void BM_RenderWithEyes(benchmark::State& state) {
    Layout l;
    l.regions = {"face"};
    l.markers = {{"a", MarkerColor::Blue, {600.0F, 560.0F}, 24, 24, 0}};
    l.groups = {{"wiggle", 0}};
    l.blendshapes = {{"jawOpen", 0, {1.0F}}};
    SynthOptions o;
    o.performance_frames = 300;
    SynthSession session(l, o);
    std::vector<std::uint8_t> frame(static_cast<std::size_t>(o.width) * o.height * 2);
    const int first = session.schedule().performance_start;
    int f = 0;
    for (auto _ : state) {
        session.render(first + (f++ % 300), frame);
        benchmark::DoNotOptimize(frame.data());
    }
}

[[maybe_unused]] const bool registered = [] {
    benchmark::RegisterBenchmark("SynthRender/eyes_moving/1280x720", BM_RenderWithEyes)
        ->Unit(benchmark::kMicrosecond);
    for (const CacheMode mode : {CacheMode::Cold, CacheMode::Cached}) {
        benchmark::RegisterBenchmark(
            (std::string("Eyes/both/1280x720/") + cacheModeName(mode)).c_str(), BM_Eyes, mode)
            ->UseManualTime();
    }
    return true;
}();

}  // namespace
}  // namespace facebox::bench
