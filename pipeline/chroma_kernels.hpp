// Internal to pipeline/: the vectorised window-moments kernels and the plumbing they share.
// Only chroma_key.cpp (which picks a kernel) and the kernel files include this.
//
// A kernel walks the window in vertical strips of at most kStripSamples chroma samples (one
// strip for any tracker window) and each strip row by row. A row is done in groups of
// vector-width chroma samples: the unclamped weights D_k = (a*U_k + b*V_k) + c of the group's
// samples and, from a second load one sample further on, those of their right neighbours (the
// next group's load shifted in; for a row's last group without its last pixel, its own samples
// shifted down a lane, the last lane masked off anyway);
// even pixels take D_k, odd pixels (D_k + D_k+1) / 2; then clamp, mask the group's pixels to
// the window (first and last group only), and sum w and w * o in float, o being the pixel's
// offset from the strip's first even pixel (small, so the products stay accurate). Rows are
// summed in float in blocks that add at most kBlockTerms terms into a float lane (blockRows),
// w * y with y counted from the block's first row (small again), and each block's sums are
// added into double accumulators: a tracker window is a block or two, so the fold to double is
// paid once a window, not once a row. A group whose loads would run past the end
// of the row takes a scalar slow path (edgeWeights), which is also where the last pixel of a
// row repeats its own sample.
//
// The weights are computed in the same operation order as the scalar reference and the kernel
// files are compiled with -ffp-contract=off, so the clamped weights equal the reference's bit
// for bit wherever the reference is not contracted itself (docs/PERFORMANCE.md); only the
// summation order differs.
#pragma once

#include <cstddef>
#include <cstdint>

#include "pipeline/chroma_key.hpp"

namespace facebox {

#if defined(__x86_64__)
WindowMoments windowMomentsSse41(const FrameView& frame, const Rect& window, const ChromaKey& key);
WindowMoments windowMomentsAvx2(const FrameView& frame, const Rect& window, const ChromaKey& key);
#endif
#if defined(__aarch64__)
WindowMoments windowMomentsNeon(const FrameView& frame, const Rect& window, const ChromaKey& key);
#endif

namespace chroma_detail {
// Everything below has internal linkage on purpose: each kernel file is compiled with its own
// -m flags, and an inline function shared by name would let the linker keep, say, the AVX2
// build of it for the SSE4.1 kernel too. For the same reason the kernel code calls no inline
// function with external linkage (std::min, std::fill, Rect::empty, ...), which unoptimised builds
// emit out of line in every file and the linker then shares.
namespace {

// Samples per strip: a window wider than 256 px is cut into strips, so that offsets inside a
// strip stay below 257 and the float products w * o lose nothing that matters (a tracker
// window is a single strip).
constexpr int kStripSamples = 128;

// Terms a float lane adds in a block of rows before the block goes into the double
// accumulators: each at most 1 (w) or 256 (w * o), so a block's float sums are exact to a few
// parts in a million at worst (the tests allow 1e-5 of the mass).
constexpr int kBlockTerms = 64;

// Rows (or 4:2:0 row pairs) of a block when a row adds `terms` terms to each lane of its float
// sums (a group's vectors that are added into one lane).
inline int blockRows(int terms) {
    const int rows = kBlockTerms / terms;
    return rows < 1 ? 1 : rows;
}

// Chroma sample k of a row: U at u[k * step], V at v[k * step].
struct SampleRow {
    const std::uint8_t* u;
    const std::uint8_t* v;
    int step;
};

template <PixelFormat F>
inline SampleRow sampleRow(const FrameView& f, int y) {
    const auto row = [&](int plane, int r) {
        return f.plane[plane] + static_cast<std::ptrdiff_t>(r) * f.stride[plane];
    };
    if constexpr (F == PixelFormat::Yuyv) {
        return {row(0, y) + 1, row(0, y) + 3, 4};
    } else if constexpr (F == PixelFormat::Yuv422p) {
        return {row(1, y), row(2, y), 1};
    } else if constexpr (F == PixelFormat::Yuv420p) {
        return {row(1, y >> 1), row(2, y >> 1), 1};
    } else {
        return {row(1, y >> 1), row(1, y >> 1) + 1, 2};
    }
}

// 4:2:0 rows 2r and 2r+1 read the same chroma row, so their weights are equal: a kernel sums
// such a pair of rows once and counts it twice.
template <PixelFormat F>
constexpr bool kPairedRows = F == PixelFormat::Yuv420p || F == PixelFormat::Nv12;

// Unclamped weight of one sample, exactly as the reference computes it.
inline float sampleWeight(const ChromaKey& key, const SampleRow& r, int k) {
    const std::ptrdiff_t i = static_cast<std::ptrdiff_t>(k) * r.step;
    return key.a * static_cast<float>(r.u[i]) + key.b * static_cast<float>(r.v[i]) + key.c;
}

// The slow path for the few vector groups that would read past the end of the row:
// out[j] = D of sample k + j, where samples past the row's last repeat it. That repeat is the
// reference's rule for the row's last (odd) pixel; anything further right is masked out.
inline void edgeWeights(const ChromaKey& key, const SampleRow& r, int k, int samples, int count,
                        float* out) {
    for (int j = 0; j < count; ++j) {
        out[j] = sampleWeight(key, r, k + j < samples ? k + j : samples - 1);
    }
}

// A vertical strip of the window: rows [y0, y1), pixels 2*k0 + o for o in [o_begin, o_end).
// o_begin is 1 when the window starts on an odd pixel.
struct Strip {
    int k0;
    int o_begin;
    int o_end;
    int y0;
    int y1;
    int samples;  // chroma samples per row of the frame (width / 2)
};

// sum w, sum w * o and sum w * y over a strip.
struct StripSums {
    double mass;
    double sum_o;
    double sum_y;
};

// The window driver: cuts the window into strips, lets the kernel sum each, and moves the
// strip's offsets to absolute x. Isa provides
//   template <PixelFormat F> static StripSums strip(const FrameView&, const ChromaKey&,
//                                                   const Strip&);
// (float sums inside a row, double across rows).
template <class Isa, PixelFormat F>
WindowMoments windowMoments(const FrameView& frame, const Rect& window, const ChromaKey& key) {
    WindowMoments m;
    if (window.x1 <= window.x0 || window.y1 <= window.y0) return m;  // not Rect::empty(): see above
    for (int xa = window.x0, xb = 0; xa < window.x1; xa = xb) {
        const int even = xa & ~1;
        xb = window.x1 < even + 2 * kStripSamples ? window.x1 : even + 2 * kStripSamples;
        const Strip s{xa >> 1, xa - even, xb - even, window.y0, window.y1, frame.width / 2};
        const StripSums t = Isa::template strip<F>(frame, key, s);
        m.mass += t.mass;
        m.sum_x += t.sum_o + 2.0 * s.k0 * t.mass;
        m.sum_y += t.sum_y;
    }
    return m;
}

template <class Isa>
WindowMoments dispatchFormat(const FrameView& frame, const Rect& window, const ChromaKey& key) {
    switch (frame.format) {
        case PixelFormat::Yuyv:
            return windowMoments<Isa, PixelFormat::Yuyv>(frame, window, key);
        case PixelFormat::Yuv422p:
            return windowMoments<Isa, PixelFormat::Yuv422p>(frame, window, key);
        case PixelFormat::Yuv420p:
            return windowMoments<Isa, PixelFormat::Yuv420p>(frame, window, key);
        case PixelFormat::Nv12:
            return windowMoments<Isa, PixelFormat::Nv12>(frame, window, key);
    }
    return windowMomentsScalar(frame, window, key);
}

}  // namespace
}  // namespace chroma_detail
}  // namespace facebox
