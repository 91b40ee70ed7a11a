// Chroma key coefficients and the scalar reference kernels (see chroma_key.hpp).
#include "pipeline/chroma_key.hpp"

#include <algorithm>
#include <array>
#include <cstdlib>
#include <stdexcept>
#include <string>
#include <string_view>

#include "pipeline/chroma_kernels.hpp"

namespace facebox {
namespace {

// BT.601 limited range to R'G'B' in [0, 1]: each of R, G, B is 255/219 (Y - 16) plus
// these multiples of (U - 128) and (V - 128), divided by 255.
constexpr double kRv = 1.596027;   // 2 (1 - Kr) 255/224
constexpr double kGu = -0.391762;  // -2 (1 - Kb) Kb / Kg 255/224
constexpr double kGv = -0.812968;  // -2 (1 - Kr) Kr / Kg 255/224
constexpr double kBu = 2.017232;   // 2 (1 - Kb) 255/224

// Pointers to chroma row `y` of a frame: U of sample k at u[k * step], V at v[k * step].
struct ChromaRow {
    const std::uint8_t* u;
    const std::uint8_t* v;
    int step;
    int samples;  // chroma samples in the row (width / 2)
};

inline ChromaRow chromaRow(const FrameView& f, int y) {
    const int n = f.width / 2;
    switch (f.format) {
        case PixelFormat::Yuyv: {
            const std::uint8_t* p = f.plane[0] + static_cast<std::ptrdiff_t>(y) * f.stride[0];
            return {p + 1, p + 3, 4, n};
        }
        case PixelFormat::Yuv422p:
            return {f.plane[1] + static_cast<std::ptrdiff_t>(y) * f.stride[1],
                    f.plane[2] + static_cast<std::ptrdiff_t>(y) * f.stride[2], 1, n};
        case PixelFormat::Yuv420p:
            return {f.plane[1] + static_cast<std::ptrdiff_t>(y >> 1) * f.stride[1],
                    f.plane[2] + static_cast<std::ptrdiff_t>(y >> 1) * f.stride[2], 1, n};
        case PixelFormat::Nv12: {
            const std::uint8_t* p = f.plane[1] + static_cast<std::ptrdiff_t>(y >> 1) * f.stride[1];
            return {p, p + 1, 2, n};
        }
    }
    return {nullptr, nullptr, 0, 0};
}

// Unclamped weight of chroma sample k.
inline float sampleValue(const ChromaKey& key, const ChromaRow& r, int k) {
    const std::ptrdiff_t i = static_cast<std::ptrdiff_t>(k) * r.step;
    return key.a * static_cast<float>(r.u[i]) + key.b * static_cast<float>(r.v[i]) + key.c;
}

// Clamped weight of pixel x (co-sited chroma, linear interpolation for odd pixels).
inline float pixelWeight(const ChromaKey& key, const ChromaRow& r, int x) {
    const int k = x >> 1;
    float d = sampleValue(key, r, k);
    if ((x & 1) != 0 && k + 1 < r.samples) d = 0.5F * (d + sampleValue(key, r, k + 1));
    return d < 0.0F ? 0.0F : (d > 1.0F ? 1.0F : d);
}

}  // namespace

ChromaKey makeChromaKey(MarkerColor color, float threshold_low, float threshold_high) {
    // d = (ku * (U - 128) + kv * (V - 128)) / 255; weight = (d - low) / (high - low).
    double ku = 0.0;
    double kv = 0.0;
    if (color == MarkerColor::Blue) {  // 2B - R - G
        ku = 2.0 * kBu - kGu;
        kv = -kRv - kGv;
    } else {  // 2G - R - B
        ku = 2.0 * kGu - kBu;
        kv = 2.0 * kGv - kRv;
    }
    const double span = static_cast<double>(threshold_high) - threshold_low;
    const double s = 1.0 / (255.0 * span);
    ChromaKey k;
    k.a = static_cast<float>(ku * s);
    k.b = static_cast<float>(kv * s);
    k.c = static_cast<float>((-128.0 * (ku + kv) / 255.0 - threshold_low) / span);
    return k;
}

ChromaKey scaleKey(const ChromaKey& key, float s) {
    // a*U + b*V + c = (a*(U - 128) + b*(V - 128)) + (c + 128 (a + b)): scale the first part.
    const float offset = key.c + 128.0F * (key.a + key.b);
    return ChromaKey{key.a * s, key.b * s, offset - 128.0F * (key.a + key.b) * s};
}

float windowSkinLuma(const FrameView& frame, const Rect& window) {
    if (window.empty()) return 0.0F;
    // Y of pixel (x, y): YUYV interleaves it at every other byte, the planar formats have a plane.
    const int step = frame.format == PixelFormat::Yuyv ? 2 : 1;
    const auto row = [&](int y) { return frame.plane[0] + static_cast<std::ptrdiff_t>(y) * frame.stride[0]; };
    const std::uint8_t* const top = row(window.y0);
    const std::uint8_t* const bottom = row(window.y1 - 1);
    const int w = window.width() - 1;
    const int h = window.height() - 1;
    // kSide samples evenly spaced along each side (corners included): no sort, no division
    // by a variable, so it costs a small part of keying the window (docs/PERFORMANCE.md).
    constexpr int kSide = kLumaSamples / 4;
    std::array<int, kLumaSamples> y{};
    int sum = 0;
    for (int j = 0; j < kSide; ++j) {
        const int x = window.x0 + j * w / (kSide - 1);
        const int r = window.y0 + j * h / (kSide - 1);
        y[4 * j + 0] = top[step * x];
        y[4 * j + 1] = bottom[step * x];
        y[4 * j + 2] = row(r)[step * window.x0];
        y[4 * j + 3] = row(r)[step * (window.x1 - 1)];
        sum += y[4 * j] + y[4 * j + 1] + y[4 * j + 2] + y[4 * j + 3];
    }
    // The mean of the samples at or above the mean: the skin, whatever darker things (the dot,
    // a neighbour's dot, the background past the face's edge) cover less than half the border.
    int upper = 0;
    int n = 0;
    for (const int v : y) {
        const bool above = v * kLumaSamples >= sum;
        upper += above ? v : 0;
        n += above ? 1 : 0;
    }
    return (static_cast<float>(upper) / static_cast<float>(n) - 16.0F) / 219.0F;
}

ChromaKey windowLumaKey(const ChromaKey& key, float luma, float reference) {
    const float lo = reference / kMaxKeyGain;
    const float hi = reference * kMaxKeyGain;
    const float l = luma < lo ? lo : (luma > hi ? hi : luma);
    return scaleKey(key, reference / l);
}

WindowMoments windowMomentsScalar(const FrameView& frame, const Rect& window,
                                  const ChromaKey& key) {
    WindowMoments m;
    for (int y = window.y0; y < window.y1; ++y) {
        const ChromaRow row = chromaRow(frame, y);
        for (int x = window.x0; x < window.x1; ++x) {
            const double w = pixelWeight(key, row, x);
            m.mass += w;
            m.sum_x += w * x;
            m.sum_y += w * y;
        }
    }
    return m;
}

void keyWindow(const FrameView& frame, const Rect& window, const ChromaKey& key, float* out,
               int out_stride) {
    for (int y = window.y0; y < window.y1; ++y) {
        float* dst = out + static_cast<std::ptrdiff_t>(y - window.y0) * out_stride;
        const ChromaRow row = chromaRow(frame, y);
        for (int x = window.x0; x < window.x1; ++x) dst[x - window.x0] = pixelWeight(key, row, x);
    }
}

std::span<const ChromaKernels> availableChromaKernels() {
    // Probed once; a kernel file is only built for its own architecture (chroma_kernels.hpp).
    static const auto table = [] {
        struct Table {
            std::array<ChromaKernels, 3> kernels;
            std::size_t size = 0;
        } t;
        t.kernels[t.size++] = ChromaKernels{"scalar", &windowMomentsScalar};
#if defined(__x86_64__)
        __builtin_cpu_init();
        if (__builtin_cpu_supports("sse4.1")) {
            t.kernels[t.size++] = ChromaKernels{"sse4.1", &windowMomentsSse41};
        }
        // The AVX2 file is built with -mfma as well, so the CPU must have both.
        if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) {
            t.kernels[t.size++] = ChromaKernels{"avx2", &windowMomentsAvx2};
        }
#elif defined(__aarch64__)
        t.kernels[t.size++] = ChromaKernels{"neon", &windowMomentsNeon};  // baseline on aarch64
#endif
        return t;
    }();
    return {table.kernels.data(), table.size};
}

const ChromaKernels& activeChromaKernels() {
    static const ChromaKernels& active = []() -> const ChromaKernels& {
        const std::span<const ChromaKernels> all = availableChromaKernels();
        const char* forced = std::getenv("FACEBOX_KERNEL");
        if (forced == nullptr || *forced == '\0') return all.back();
        std::string names;
        for (const ChromaKernels& k : all) {
            if (std::string_view(k.name) == forced) return k;
            names += names.empty() ? k.name : std::string(", ") + k.name;
        }
        // A silent fallback would make a forced benchmark measure the wrong kernel.
        throw std::runtime_error("FACEBOX_KERNEL=" + std::string(forced) +
                                 ": no such kernel on this CPU (available: " + names + ")");
    }();
    return active;
}

}  // namespace facebox
