// Synthetic scenes for the micro-benchmarks: programmatic marker layouts on the synthetic face,
// their motion, a calibration profile that fits them, and rendered YUYV frames.
//
// A scene is a grid of N markers inside the face (an ellipse of about 480 x 580 px around the
// middle of a 1280x720 frame), spaced as widely as N allows, colours alternating like a
// checkerboard, windows of 28-40 px. The same offsets, windows and dot size are used at every
// frame size, so a 1920x1080 scene has exactly the markers of the 1280x720 one and differs
// only in the pixels the tracker never reads. The top rows form the region "upper", the rest
// "lower"; each region gets its own blendshapes, one per group, each a random (well
// conditioned) displacement of the region's markers. Markers move as the linear face model
// the solver assumes (rest + sum_j w_j D_j) plus camera shake, with weights that are periodic
// over the scene's frames and zero about half the time, so a benchmark can cycle the frames
// forever with motion that stays smooth (prediction works) and an NNLS active set that changes.
//
// Frames are rendered by hal/synth's SynthSession (shaded face, sensor noise, anti-aliased
// dots). The 32 frames (59 MB at 1280x720) are cycled; that alone does not take them out of
// this VM's last-level cache, so the "cold" benchmarks also evict each frame (evictFrame).
#pragma once

#include <benchmark/benchmark.h>

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "pipeline/layout.hpp"
#include "pipeline/pipeline.hpp"
#include "pipeline/profile.hpp"
#include "pipeline/types.hpp"

namespace facebox::bench {

struct SceneSpec {
    int markers = 40;
    int upper_markers = 10;  // the first (top) markers form region "upper"
    int upper_shapes = 4;    // blendshapes of region "upper"
    int lower_shapes = 14;   // blendshapes of region "lower"
    int width = 1280;
    int height = 720;
    int frames = 32;         // one period of the motion
    bool render = true;      // false: positions only (solver and smoothing benchmarks)
    int hidden_marker = -1;  // a marker whose dot is not painted (re-acquisition every frame)
    std::uint64_t seed = 7;

    [[nodiscard]] std::string key() const;
};

struct Scene {
    SceneSpec spec;
    Layout layout;
    Profile profile;                                // exact calibration of the scene's face model
    std::vector<std::vector<Vec2>> truth;           // [frame][marker], shake included
    std::vector<std::vector<float>> weights;        // [frame][blendshape]
    std::vector<std::vector<std::uint8_t>> pixels;  // [frame] YUYV, if rendered

    [[nodiscard]] int frameCount() const { return spec.frames; }
    // View of frame i (cycled); sequence and timestamp follow `tick`, which keeps growing
    // across cycles so time-driven filters never see time go backwards.
    [[nodiscard]] FrameView frame(std::int64_t tick) const;
};

// The scene for a spec, built on first use. Only the most recent scene is kept (a rendered
// 1920x1080 scene is 133 MB), so benchmarks that share a scene are registered next to each other.
const Scene& scene(const SceneSpec& spec);

// The shipped default layout (config/facebox.toml, 40 markers) on SynthSession's own
// performance: `frames` consecutive frames played forwards then backwards (a smooth loop).
struct DefaultScene {
    Layout layout;
    PipelineParams params;
    std::vector<std::vector<Vec2>> truth;
    std::vector<std::vector<std::uint8_t>> pixels;
    [[nodiscard]] FrameView frame(std::int64_t tick) const;
};
const DefaultScene& defaultScene();

// Evicts a frame's pixels from every cache level (clflush on x86-64, dc civac on aarch64; a
// no-op elsewhere). A camera frame arrives by DMA and is not in the cache when the tracker
// reads it; cycling a few dozen frames is not enough to get there on a machine with a large
// last-level cache (this VM keeps about 100 MB), so the "cold" benchmarks evict each frame,
// untimed, before tracking it.
void evictFrame(const FrameView& frame);

// How a tracking benchmark treats the cache: Cold evicts every frame before it is tracked
// (what a camera delivers), Cached leaves the cycled frames where they are (the compute alone).
enum class CacheMode { Cold, Cached };
const char* cacheModeName(CacheMode mode);

// Nanoseconds per frame at 30 fps, for timestamps.
inline constexpr std::int64_t kFrameNs = 33'333'333;

// Per-frame times of a manually timed benchmark (steady clock around the call, as
// `facebox bench` does), reported as counters p50_us and p99_us next to Google Benchmark's mean.
class FrameTimes {
  public:
    explicit FrameTimes(const benchmark::State& state);
    // Records one frame and hands its time to the benchmark (UseManualTime).
    void add(benchmark::State& state, std::int64_t ns);
    void report(benchmark::State& state);

  private:
    std::vector<std::int64_t> ns_;
};

std::int64_t steadyNs();

// Adds "lost" (markers lost per frame, averaged; 0 means the benchmark measured steady
// tracking) and "per_marker" (time per marker) counters.
void addTrackingCounters(benchmark::State& state, std::size_t markers, std::int64_t lost_total);

}  // namespace facebox::bench
