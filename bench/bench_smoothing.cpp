// Micro-benchmarks of the smoothing filters on 40 markers: one apply() per iteration (one
// frame), moving average over the thesis' 4 samples and One Euro with the shipped config's
// parameters, on the 40-marker scene's positions with 30 fps timestamps that keep increasing.
#include <benchmark/benchmark.h>

#include <vector>

#include "bench/scene.hpp"
#include "pipeline/smoothing.hpp"

namespace facebox::bench {
namespace {

const Scene& positions40() {
    SceneSpec spec;
    spec.render = false;
    spec.frames = 256;
    return scene(spec);
}

void movingAverage(benchmark::State& state) {
    const Scene& s = positions40();
    MovingAverage filter(4, s.layout.markers.size());
    std::vector<Vec2> out(s.layout.markers.size());
    std::size_t t = 0;
    for (auto _ : state) {
        filter.apply(s.truth[t], out);
        benchmark::DoNotOptimize(out.data());
        benchmark::ClobberMemory();
        t = (t + 1) % s.truth.size();
    }
}

void oneEuro(benchmark::State& state) {
    const Scene& s = positions40();
    OneEuro filter(1.5, 0.3, 3.0, s.layout.markers.size());  // config/facebox.toml's
    std::vector<Vec2> out(s.layout.markers.size());
    std::int64_t tick = 0;
    for (auto _ : state) {
        const std::size_t t = static_cast<std::size_t>(tick) % s.truth.size();
        filter.apply(s.truth[t], tick * kFrameNs, out);
        benchmark::DoNotOptimize(out.data());
        benchmark::ClobberMemory();
        ++tick;
    }
}

BENCHMARK(movingAverage)->Name("Smooth/MovingAverage/40markers");
BENCHMARK(oneEuro)->Name("Smooth/OneEuro/40markers");

}  // namespace
}  // namespace facebox::bench
