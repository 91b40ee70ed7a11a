// Micro-benchmark of the whole per-frame pipeline, Pipeline::process(): tracking, smoothing
// and the solve, as the daemon runs it, with the shipped config's parameters (One Euro,
// acceleration prediction, 2 passes, ridge 1e-3). 40 grid markers, 18 blendshapes in 2
// regions ("upper" 10 markers / 4, "lower" 30 / 14), 1280x720 YUYV, exact calibration
// (bench/scene.hpp); the 32 frames are cycled after one warm-up cycle, timestamps at 30 fps.
// "cold" evicts each frame from the caches first (untimed), "cached" does not; time is the
// steady clock around process(), with per-frame p50_us / p99_us counters (bench_tracker.cpp).
#include <benchmark/benchmark.h>

#include <memory>

#include "bench/scene.hpp"
#include "firmware-app/config/default_config.hpp"
#include "pipeline/pipeline.hpp"

namespace facebox::bench {
namespace {

void pipelineBenchmark(benchmark::State& state, CacheMode mode) {
    SceneSpec spec;  // 40 markers, 4 + 14 blendshapes, 1280x720: Track/40markers/1280x720's scene
    const Scene& s = scene(spec);
    Pipeline pipeline(s.layout, defaultConfig().pipeline);
    pipeline.setProfile(std::make_shared<const Profile>(s.profile), true);
    FrameResult result = pipeline.makeResult();
    std::int64_t tick = 0;
    for (; tick < s.frameCount(); ++tick) pipeline.process(s.frame(tick), result);  // warm-up
    FrameTimes times(state);
    std::int64_t lost = 0;
    for (auto _ : state) {
        const FrameView f = s.frame(tick++);
        if (mode == CacheMode::Cold) evictFrame(f);
        const std::int64_t t0 = steadyNs();
        pipeline.process(f, result);
        times.add(state, steadyNs() - t0);
        benchmark::DoNotOptimize(result.weights.data());
        benchmark::ClobberMemory();
        lost += result.lost;
    }
    state.SetLabel(pipeline.tracker().kernels().name);
    times.report(state);
    addTrackingCounters(state, result.markers.size(), lost);
}

BENCHMARK_CAPTURE(pipelineBenchmark, cold, CacheMode::Cold)
    ->Name("Pipeline/40markers_18bs/1280x720/cold")
    ->UseManualTime();
BENCHMARK_CAPTURE(pipelineBenchmark, cached, CacheMode::Cached)
    ->Name("Pipeline/40markers_18bs/1280x720/cached")
    ->UseManualTime();

}  // namespace
}  // namespace facebox::bench
