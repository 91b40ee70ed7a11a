// Micro-benchmarks of the tracker: one Tracker::track() call per iteration, i.e. one frame of
// all markers (prediction, one or two centre-of-mass passes, the merge check, and
// re-acquisition when a marker is lost), with the kernel activeChromaKernels() picks
// (FACEBOX_KERNEL forces another; the label shows which one ran).
//
//  - Track/<N>markers/<W>x<H>/<cache>: the scaling runs, 40/100/200 grid markers
//    (bench/scene.hpp) at 1280x720 and 1920x1080. The markers are the same at both sizes, so
//    the two differ only in the frame's size.
//  - TrackDefaultLayout/1280x720/<cache>: the shipped 40-marker layout on the synthetic
//    performance, the case `facebox bench` times.
//  - TrackOneLost/40markers/1280x720/<cache>: the 40-marker grid with one dot never painted, so
//    that marker is re-acquired (and fails) every frame: the cost a lost marker adds.
//
// <cache> is "cold" (each frame evicted from the caches before it is tracked, untimed: what a
// camera delivers) or "cached" (frames cycled as they are: the compute alone). Frames cycle
// through the scene (32 frames); the tracker is warmed up over one cycle before timing. Time is
// the steady clock around track() (manual time), with the per-frame median and 99th percentile
// as counters p50_us and p99_us; `lost` = markers lost per frame (0 for the scaling runs:
// they measure steady tracking), `per_marker` = mean time per marker, `window_px` = mean search
// window area.
#include <benchmark/benchmark.h>

#include <string>
#include <vector>

#include "bench/scene.hpp"
#include "pipeline/tracker.hpp"

namespace facebox::bench {
namespace {

// Frames from `frameAt(tick)`, tracked by `tracker` after a warm-up of `warmup` frames.
template <class FrameAt>
void trackFrames(benchmark::State& state, const Layout& layout, Tracker& tracker, CacheMode mode,
                 int warmup, FrameAt frameAt) {
    std::vector<MarkerObservation> out(tracker.markerCount());
    std::int64_t tick = 0;
    for (; tick < warmup; ++tick) tracker.track(frameAt(tick), out);
    FrameTimes times(state);
    std::int64_t lost = 0;
    for (auto _ : state) {
        const FrameView f = frameAt(tick++);
        if (mode == CacheMode::Cold) evictFrame(f);
        const std::int64_t t0 = steadyNs();
        tracker.track(f, out);
        times.add(state, steadyNs() - t0);
        benchmark::DoNotOptimize(out.data());
        benchmark::ClobberMemory();
        for (const MarkerObservation& o : out) lost += o.lost ? 1 : 0;
    }
    state.SetLabel(tracker.kernels().name);
    times.report(state);
    addTrackingCounters(state, out.size(), lost);
    // Mean search window, pixels: what the per-marker time scales with.
    double area = 0.0;
    for (const MarkerDef& m : layout.markers) area += static_cast<double>(m.window_w) * m.window_h;
    state.counters["window_px"] = area / static_cast<double>(layout.markers.size());
}

void trackScene(benchmark::State& state, const SceneSpec& spec, CacheMode mode) {
    const Scene& s = scene(spec);
    Tracker tracker(s.layout, TrackingParams{});  // the defaults are the shipped config's
    tracker.reset(s.truth[0]);
    trackFrames(state, s.layout, tracker, mode, s.frameCount(),
                [&](std::int64_t t) { return s.frame(t); });
}

void trackDefaultLayout(benchmark::State& state, CacheMode mode) {
    const DefaultScene& s = defaultScene();
    Tracker tracker(s.layout, s.params.tracking);
    tracker.reset(s.truth[0]);
    trackFrames(state, s.layout, tracker, mode, 64, [&](std::int64_t t) { return s.frame(t); });
}

void registerBoth(const std::string& name, auto fn, auto... args) {
    for (const CacheMode mode : {CacheMode::Cold, CacheMode::Cached}) {
        benchmark::RegisterBenchmark((name + "/" + cacheModeName(mode)).c_str(), fn, args..., mode)
            ->UseManualTime();
    }
}

[[maybe_unused]] const bool registered = [] {
    for (const auto& [w, h] : {std::pair{1280, 720}, std::pair{1920, 1080}}) {
        for (const int n : {40, 100, 200}) {
            SceneSpec spec;
            spec.markers = n;
            spec.upper_markers = n / 4;
            spec.width = w;
            spec.height = h;
            registerBoth("Track/" + std::to_string(n) + "markers/" + std::to_string(w) + "x" +
                             std::to_string(h),
                         trackScene, spec);
        }
    }
    SceneSpec lost;
    lost.hidden_marker = 17;  // a lower-region marker in the middle of the grid
    registerBoth("TrackOneLost/40markers/1280x720", trackScene, lost);
    registerBoth("TrackDefaultLayout/1280x720", trackDefaultLayout);
    return true;
}();

}  // namespace
}  // namespace facebox::bench
