// Builds the micro-benchmarks' synthetic scenes (see scene.hpp): grid layouts, the linear
// motion model and its exact calibration profile, and the rendered frames.
#include "bench/scene.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

#if defined(__x86_64__)
#include <emmintrin.h>
#endif

#include "firmware-app/config/default_config.hpp"
#include "hal/synth/random.hpp"
#include "hal/synth/session.hpp"
#include "pipeline/calibration.hpp"

namespace facebox::bench {
namespace {

constexpr double kTwoPi = 6.283185307179586;
// The face's marker area, pixels, as offsets from the middle of the frame (a little low, like
// the synthetic face).
constexpr double kHalfWidth = 240.0;
constexpr double kHalfHeight = 290.0;
constexpr double kCentreDown = 10.0;
// Same-colour neighbours sit diagonally one spacing away; a 40 px window (half 20) plus a 6 px
// dot needs 26 px of it, so 32 px keeps a margin for the markers' relative motion.
constexpr double kMinSpacing = 32.0;
constexpr double kDotRadius = 5.0;  // pixels, at every frame size

struct GridPoint {
    int col, row;
    double x, y;  // offset from the face centre
};

// N grid points inside the face ellipse, spaced as widely as N allows, row-major.
std::vector<GridPoint> gridPoints(int n) {
    const double area = kTwoPi / 2.0 * kHalfWidth * kHalfHeight;
    for (double s = std::floor(std::sqrt(area / n)); s >= kMinSpacing; s -= 0.5) {
        std::vector<std::pair<double, GridPoint>> inside;
        const int cols = static_cast<int>(kHalfWidth / s);
        const int rows = static_cast<int>(kHalfHeight / s);
        for (int r = -rows; r <= rows; ++r) {
            for (int c = -cols; c <= cols; ++c) {
                const double x = c * s;
                const double y = r * s;
                const double e =
                    (x * x) / (kHalfWidth * kHalfWidth) + (y * y) / (kHalfHeight * kHalfHeight);
                if (e <= 1.0) inside.push_back({e, GridPoint{c, r, x, y}});
            }
        }
        if (static_cast<int>(inside.size()) < n) continue;
        // Keep the n innermost, then read them row by row (top region first).
        std::stable_sort(inside.begin(), inside.end(),
                         [](const auto& a, const auto& b) { return a.first < b.first; });
        std::vector<GridPoint> pts;
        for (int i = 0; i < n; ++i) pts.push_back(inside[i].second);
        std::sort(pts.begin(), pts.end(), [](const GridPoint& a, const GridPoint& b) {
            return a.row != b.row ? a.row < b.row : a.col < b.col;
        });
        return pts;
    }
    throw std::invalid_argument("bench scene: too many markers for the face at 32 px spacing");
}

Layout gridLayout(const SceneSpec& spec, std::vector<Vec2>& rest) {
    const std::vector<GridPoint> pts = gridPoints(spec.markers);
    Layout l;
    l.regions = {"upper", "lower"};
    const double cx = spec.width / 2.0;
    const double cy = spec.height / 2.0 + kCentreDown;
    rest.clear();
    for (int i = 0; i < spec.markers; ++i) {
        const GridPoint& p = pts[i];
        const int c = p.col + 64;  // non-negative for the modular patterns below
        const int r = p.row + 64;
        MarkerDef m;
        m.name = "m" + std::to_string(i);
        m.color = ((c + r) & 1) != 0 ? MarkerColor::Green : MarkerColor::Blue;
        m.at = Vec2{static_cast<float>(cx + p.x), static_cast<float>(cy + p.y)};
        m.window_w = 28 + 4 * ((3 * c + 5 * r) % 4);  // 28, 32, 36 or 40
        m.window_h = 28 + 4 * ((c + 2 * r + 1) % 4);
        m.region = i < spec.upper_markers ? 0 : 1;
        l.markers.push_back(m);
        rest.push_back(m.at);
    }
    const int shapes[2] = {spec.upper_shapes, spec.lower_shapes};
    for (int region = 0; region < 2; ++region) {
        for (int k = 0; k < shapes[region]; ++k) {
            const int g = static_cast<int>(l.groups.size());
            l.groups.push_back(GroupDef{"g" + std::to_string(g), region});
            BlendshapeDef b;
            b.name = "b" + std::to_string(g);
            b.group = g;
            b.influence.assign(l.markers.size(), 0.0F);
            for (std::size_t i = 0; i < l.markers.size(); ++i) {
                if (l.markers[i].region == region) b.influence[i] = 1.0F;
            }
            l.blendshapes.push_back(std::move(b));
        }
    }
    return l;
}

// Displacement of each blendshape at weight 1: a smooth "muscle pull" (a Gaussian bump of a
// few px around one of the region's markers, so neighbours move together as skin does) plus
// an independent part per marker that keeps the basis well conditioned.
std::vector<std::vector<Vec2>> displacements(const Layout& l, synth::Rng& rng) {
    std::vector<std::vector<Vec2>> d;
    for (const BlendshapeDef& b : l.blendshapes) {
        const std::vector<int> members = l.regionMarkers(l.groups[b.group].region);
        const Vec2 centre = l.markers[members[rng.next() % members.size()]].at;
        const double angle = rng.uniform(0.0, kTwoPi);
        const double amp = rng.uniform(2.0, 4.0);
        std::vector<Vec2> field(l.markers.size());
        for (const int i : members) {
            const double dx = l.markers[i].at.x - centre.x;
            const double dy = l.markers[i].at.y - centre.y;
            const double bump = amp * std::exp(-(dx * dx + dy * dy) / (2.0 * 120.0 * 120.0));
            field[i] = Vec2{static_cast<float>(bump * std::cos(angle) + rng.gaussian()),
                            static_cast<float>(bump * std::sin(angle) + rng.gaussian())};
        }
        d.push_back(std::move(field));
    }
    return d;
}

SynthOptions synthOptions(int width, int height, std::uint64_t seed) {
    SynthOptions o;
    o.width = width;
    o.height = height;
    o.seed = seed;
    o.dot_radius_px = kDotRadius * 1280.0 / width;  // SynthOptions scales it with the width
    o.performance_frames = 1;                       // its own timeline is not used
    o.rest_frames = 1;
    o.ramp_frames = 0;
    o.hold_frames = 1;
    return o;
}

std::unique_ptr<Scene> buildScene(const SceneSpec& spec) {
    auto s = std::make_unique<Scene>();
    s->spec = spec;
    std::vector<Vec2> rest;
    s->layout = gridLayout(spec, rest);
    synth::Rng rng(spec.seed);
    const std::vector<std::vector<Vec2>> d = displacements(s->layout, rng);
    // Calibration: group g's pose is rest + its one blendshape at weight 1.
    std::vector<std::vector<Vec2>> poses;
    for (const std::vector<Vec2>& field : d) {
        std::vector<Vec2> pose = rest;
        for (std::size_t i = 0; i < pose.size(); ++i) pose[i] = pose[i] + field[i];
        poses.push_back(std::move(pose));
    }
    s->profile = makeProfile(s->layout, rest, poses);

    // Weights: a * sin(2 pi h t / F + phase) clamped to [0, 1], h = 1 or 2 cycles per period;
    // shake: a smooth sway of about 0.3 px. Both periodic over the F frames.
    const std::size_t nb = s->layout.blendshapes.size();
    std::vector<double> amp(nb), phase(nb), harmonic(nb);
    for (std::size_t j = 0; j < nb; ++j) {
        amp[j] = rng.uniform(0.5, 1.1);
        phase[j] = rng.uniform(0.0, kTwoPi);
        harmonic[j] = rng.uniform() < 0.3 ? 2.0 : 1.0;
    }
    const double shake_phase[2] = {rng.uniform(0.0, kTwoPi), rng.uniform(0.0, kTwoPi)};
    const int f = spec.frames;
    for (int t = 0; t < f; ++t) {
        const double u = kTwoPi * t / f;
        std::vector<float> w(nb);
        for (std::size_t j = 0; j < nb; ++j) {
            w[j] = static_cast<float>(
                std::clamp(amp[j] * std::sin(harmonic[j] * u + phase[j]), 0.0, 1.0));
        }
        const Vec2 shake{static_cast<float>(0.3 * std::sin(u + shake_phase[0])),
                         static_cast<float>(0.3 * std::sin(u + shake_phase[1]))};
        std::vector<Vec2> p = rest;
        for (std::size_t i = 0; i < p.size(); ++i) {
            for (std::size_t j = 0; j < nb; ++j) p[i] = p[i] + w[j] * d[j][i];
            p[i] = p[i] + shake;
        }
        s->weights.push_back(std::move(w));
        s->truth.push_back(std::move(p));
    }

    if (spec.render) {
        SynthSession session(s->layout, synthOptions(spec.width, spec.height, spec.seed));
        const std::size_t bytes = static_cast<std::size_t>(spec.width) * spec.height * 2;
        for (int t = 0; t < f; ++t) {
            std::vector<Vec2> centres = s->truth[t];
            // Off the frame: the renderer skips it, so the marker stays lost.
            if (spec.hidden_marker >= 0) centres[spec.hidden_marker] = Vec2{-1000.0F, -1000.0F};
            std::vector<std::uint8_t> px(bytes);
            session.renderMarkers(centres, t, px);
            s->pixels.push_back(std::move(px));
        }
    }
    return s;
}

FrameView yuyvView(const std::vector<std::uint8_t>& px, int width, int height, std::int64_t tick) {
    FrameView v;
    v.format = PixelFormat::Yuyv;
    v.width = width;
    v.height = height;
    v.plane[0] = px.data();
    v.stride[0] = 2 * width;
    v.sequence = static_cast<std::uint64_t>(tick);
    v.timestamp_ns = tick * kFrameNs;
    return v;
}

}  // namespace

std::string SceneSpec::key() const {
    return std::to_string(markers) + "/" + std::to_string(upper_markers) + "/" +
           std::to_string(upper_shapes) + "/" + std::to_string(lower_shapes) + "/" +
           std::to_string(width) + "x" + std::to_string(height) + "/" + std::to_string(frames) +
           "/" + std::to_string(render) + "/" + std::to_string(hidden_marker) + "/" +
           std::to_string(seed);
}

FrameView Scene::frame(std::int64_t tick) const {
    const auto i = static_cast<std::size_t>(tick % spec.frames);
    return yuyvView(pixels[i], spec.width, spec.height, tick);
}

const Scene& scene(const SceneSpec& spec) {
    static std::unique_ptr<Scene> cached;
    if (!cached || cached->spec.key() != spec.key()) {
        cached.reset();  // free the old frames before rendering the new ones
        cached = buildScene(spec);
    }
    return *cached;
}

FrameView DefaultScene::frame(std::int64_t tick) const {
    // Forwards then backwards: 0 1 .. F-1 F-2 .. 1 0 1 ..
    const auto f = static_cast<std::int64_t>(pixels.size());
    const std::int64_t period = 2 * f - 2;
    std::int64_t i = tick % period;
    if (i >= f) i = period - i;
    return yuyvView(pixels[static_cast<std::size_t>(i)], 1280, 720, tick);
}

const DefaultScene& defaultScene() {
    static const DefaultScene s = [] {
        DefaultScene d;
        const Config config = defaultConfig();
        d.layout = config.layout;
        d.params = config.pipeline;
        SynthOptions o;  // the demo camera's: 1280x720, noise, shake, 5 px dots
        o.performance_frames = 300;
        SynthSession session(d.layout, o);
        // 3 s into the performance: speech and expressions under way.
        const int first = session.schedule().performance_start + 90;
        std::vector<float> weights(d.layout.blendshapes.size());
        for (int t = 0; t < 32; ++t) {
            std::vector<Vec2> markers(d.layout.markers.size());
            session.truth(first + t, weights, markers);
            std::vector<std::uint8_t> px(static_cast<std::size_t>(1280) * 720 * 2);
            session.render(first + t, px);
            d.truth.push_back(std::move(markers));
            d.pixels.push_back(std::move(px));
        }
        return d;
    }();
    return s;
}

void evictFrame(const FrameView& frame) {
    const int planes =
        frame.format == PixelFormat::Yuyv ? 1 : (frame.format == PixelFormat::Nv12 ? 2 : 3);
    for (int p = 0; p < planes; ++p) {
        const int rows =
            p == 0 || frame.format == PixelFormat::Yuv422p ? frame.height : (frame.height + 1) / 2;
        const std::uint8_t* const begin = frame.plane[p];
        const std::uint8_t* const end = begin + static_cast<std::ptrdiff_t>(rows) * frame.stride[p];
        for (const std::uint8_t* q = begin; q < end; q += 64) {
#if defined(__x86_64__)
            _mm_clflush(q);
#elif defined(__aarch64__)
            asm volatile("dc civac, %0" : : "r"(q) : "memory");
#endif
        }
    }
#if defined(__x86_64__)
    _mm_mfence();
#elif defined(__aarch64__)
    asm volatile("dsb ish" : : : "memory");
#endif
}

FrameTimes::FrameTimes(const benchmark::State& state) {
    ns_.reserve(static_cast<std::size_t>(state.max_iterations));  // no allocation while timing
}

void FrameTimes::add(benchmark::State& state, std::int64_t ns) {
    state.SetIterationTime(1e-9 * static_cast<double>(ns));
    ns_.push_back(ns);
}

void FrameTimes::report(benchmark::State& state) {
    if (ns_.empty()) return;
    std::sort(ns_.begin(), ns_.end());
    const auto at = [&](double q) {
        return 1e-3 *
               static_cast<double>(
                   ns_[static_cast<std::size_t>(q * static_cast<double>(ns_.size() - 1) + 0.5)]);
    };
    state.counters["p50_us"] = at(0.5);
    state.counters["p99_us"] = at(0.99);
}

std::int64_t steadyNs() {
    return std::chrono::duration_cast<std::chrono::nanoseconds>(
               std::chrono::steady_clock::now().time_since_epoch())
        .count();
}

const char* cacheModeName(CacheMode mode) {
    return mode == CacheMode::Cold ? "cold" : "cached";
}

void addTrackingCounters(benchmark::State& state, std::size_t markers, std::int64_t lost_total) {
    state.counters["lost"] =
        benchmark::Counter(static_cast<double>(lost_total), benchmark::Counter::kAvgIterations);
    state.counters["per_marker"] = benchmark::Counter(
        static_cast<double>(markers),
        benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}

}  // namespace facebox::bench
