// Micro-benchmarks of the chroma key: the window-moments kernel of every kernel set this CPU
// can run (scalar reference, sse4.1, avx2, neon), by name, on 16x16, 32x32 and 48x64 windows,
// and the scalar keyWindow that re-acquisition uses on its widened window.
//
// Frame: one 1280x720 YUYV frame of the synthetic face with the default layout's dots. The
// windows sit on the 40 dots at random sub-pixel offsets (the kernels are branch-free, so
// content hardly matters, but this is what tracking reads) and are cycled one per iteration.
// A single frame stays in the cache: these are the kernels' compute cost; the tracker
// benchmarks (bench_tracker.cpp) cycle many frames and include the memory traffic.
#include <benchmark/benchmark.h>

#include <string>
#include <vector>

#include "bench/scene.hpp"
#include "hal/synth/random.hpp"
#include "pipeline/chroma_key.hpp"

namespace facebox::bench {
namespace {

struct WindowSet {
    FrameView frame;
    std::vector<Rect> windows;
};

// 64 windows of w x h on the default scene's first frame, centred on its dots.
WindowSet windowsOf(int w, int h) {
    const DefaultScene& s = defaultScene();
    WindowSet set{s.frame(0), {}};
    synth::Rng rng(3);
    for (int i = 0; i < 64; ++i) {
        const Vec2 dot = s.truth[0][static_cast<std::size_t>(i) % s.truth[0].size()];
        const Vec2 c{dot.x + static_cast<float>(rng.uniform(-1.5, 1.5)),
                     dot.y + static_cast<float>(rng.uniform(-1.5, 1.5))};
        set.windows.push_back(centredWindow(c, w, h, set.frame.width, set.frame.height));
    }
    return set;
}

void momentsBenchmark(benchmark::State& state, const ChromaKernels* kernels, int w, int h) {
    const WindowSet set = windowsOf(w, h);
    const ChromaKey key = makeChromaKey(MarkerColor::Blue, 0.10F, 0.50F);
    std::size_t i = 0;
    for (auto _ : state) {
        const WindowMoments m = kernels->moments(set.frame, set.windows[i], key);
        benchmark::DoNotOptimize(m);
        i = (i + 1) % set.windows.size();
    }
    state.SetLabel(kernels->name);
    // Pixels per nanosecond (a rate of w*h*1e-9 per second).
    state.counters["Gpx_per_s"] = benchmark::Counter(static_cast<double>(w) * h * 1e-9,
                                                     benchmark::Counter::kIsIterationInvariantRate);
}

void keyWindowBenchmark(benchmark::State& state, int w, int h) {
    const WindowSet set = windowsOf(w, h);
    const ChromaKey key = makeChromaKey(MarkerColor::Blue, 0.10F, 0.50F);
    std::vector<float> out(static_cast<std::size_t>(w) * h);
    std::size_t i = 0;
    for (auto _ : state) {
        const Rect& r = set.windows[i];
        keyWindow(set.frame, r, key, out.data(), r.width());
        benchmark::DoNotOptimize(out.data());
        benchmark::ClobberMemory();
        i = (i + 1) % set.windows.size();
    }
}

// Registered at start-up because the kernel list is only known at run time.
[[maybe_unused]] const bool registered = [] {
    const std::pair<int, int> sizes[] = {{16, 16}, {32, 32}, {48, 64}};
    for (const ChromaKernels& k : availableChromaKernels()) {
        for (const auto& [w, h] : sizes) {
            const std::string name = std::string("Moments/") + k.name + "/" + std::to_string(w) +
                                     "x" + std::to_string(h);
            benchmark::RegisterBenchmark(name.c_str(), momentsBenchmark, &k, w, h);
        }
    }
    // 3x the default layout's 32x32 and 32x44 windows (tracking.reacquire_scale = 3).
    for (const auto& [w, h] : {std::pair{96, 96}, std::pair{96, 132}}) {
        const std::string name = "KeyWindow/scalar/" + std::to_string(w) + "x" + std::to_string(h);
        benchmark::RegisterBenchmark(name.c_str(), keyWindowBenchmark, w, h);
    }
    return true;
}();

}  // namespace
}  // namespace facebox::bench
