// NEON window-moments kernel (aarch64, where NEON is baseline: always picked there).
// Built with -ffp-contract=off on this file; the structure shared with the other kernels is
// described in chroma_kernels.hpp. A group is 8 chroma samples (two 4-lane halves), 16
// pixels; vld4/vld2 deinterleave YUYV and NV12 as they load. FMA is used for the sums only,
// never for the weights.
#if defined(__aarch64__)

#include <arm_neon.h>

#include "pipeline/chroma_kernels.hpp"

namespace facebox {
namespace {

using chroma_detail::SampleRow;
using chroma_detail::Strip;
using chroma_detail::StripSums;

struct Neon {
    // Unclamped weights of 8 samples k .. k+7 (lo: k .. k+3, hi: k+4 .. k+7).
    struct D8 {
        float32x4_t lo, hi;
    };

    // The reference's operation order, (a*u + b*v) + c, on 4 samples as u32 lanes.
    static float32x4_t weight4(const ChromaKey& key, uint32x4_t u, uint32x4_t v) {
        const float32x4_t au = vmulq_n_f32(vcvtq_f32_u32(u), key.a);
        const float32x4_t bv = vmulq_n_f32(vcvtq_f32_u32(v), key.b);
        return vaddq_f32(vaddq_f32(au, bv), vdupq_n_f32(key.c));
    }

    static D8 weight8(const ChromaKey& key, uint8x8_t u8, uint8x8_t v8) {
        const uint16x8_t u = vmovl_u8(u8);
        const uint16x8_t v = vmovl_u8(v8);
        return {weight4(key, vmovl_u16(vget_low_u16(u)), vmovl_u16(vget_low_u16(v))),
                weight4(key, vmovl_u16(vget_high_u16(u)), vmovl_u16(vget_high_u16(v)))};
    }

    // D of samples k .. k+7 of a row; all of them must exist.
    template <PixelFormat F>
    static D8 load8(const ChromaKey& key, const SampleRow& row, std::ptrdiff_t k) {
        if constexpr (F == PixelFormat::Yuyv) {
            const uint8x8x4_t p = vld4_u8(row.u - 1 + 4 * k);  // Y0, U, Y1, V
            return weight8(key, p.val[1], p.val[3]);
        } else if constexpr (F == PixelFormat::Nv12) {
            const uint8x8x2_t p = vld2_u8(row.u + 2 * k);  // U, V
            return weight8(key, p.val[0], p.val[1]);
        } else {
            return weight8(key, vld1_u8(row.u + k), vld1_u8(row.v + k));
        }
    }

    // Pixel offsets o of group g's four quarters (zip keeps pixel order: quarter q holds
    // pixels 4q .. 4q+3). A table, so that the FMAs take them straight from memory.
    struct Offsets {
        float lane[chroma_detail::kStripSamples / 8][4][4];
    };
    static constexpr Offsets kOffsets = [] {
        Offsets t{};
        for (int g = 0; g < chroma_detail::kStripSamples / 8; ++g) {
            for (int j = 0; j < 16; ++j) t.lane[g][j / 4][j % 4] = static_cast<float>(16 * g + j);
        }
        return t;
    }();

    // Lanes of the first and the last group of a strip row that lie inside the window (the
    // same for every row, so computed once per strip).
    struct EdgeMasks {
        uint32x4_t first[4], last[4];
    };

    static EdgeMasks edgeMasks(const Strip& s, int groups) {
        const float32x4_t begin = vdupq_n_f32(static_cast<float>(s.o_begin));
        const float32x4_t end = vdupq_n_f32(static_cast<float>(s.o_end));
        EdgeMasks e;
        for (int q = 0; q < 4; ++q) {
            const float32x4_t f = vld1q_f32(kOffsets.lane[0][q]);
            const float32x4_t l = vld1q_f32(kOffsets.lane[groups - 1][q]);
            e.first[q] = vandq_u32(vcgeq_f32(f, begin), vcltq_f32(f, end));
            e.last[q] = vandq_u32(vcgeq_f32(l, begin), vcltq_f32(l, end));
        }
        return e;
    }

    // Float sums of one row, in two accumulators each to shorten the dependency chains.
    struct RowSums {
        float32x4_t mass[2], sum[2];
    };

    static float32x4_t clamp01(float32x4_t w) {
        return vminq_f32(vmaxq_f32(w, vdupq_n_f32(0.0F)), vdupq_n_f32(1.0F));
    }

    static float32x4_t mask(float32x4_t w, uint32x4_t m) {
        return vreinterpretq_f32_u32(vandq_u32(vreinterpretq_u32_f32(w), m));
    }

    // One group of 16 pixels from D of its samples (even) and of their right neighbours (next).
    static void group(const D8& even, const D8& next, int g, int groups, const EdgeMasks& e,
                      RowSums& r) {
        const float32x4x2_t a = vzipq_f32(even.lo, vmulq_n_f32(vaddq_f32(even.lo, next.lo), 0.5F));
        const float32x4x2_t b = vzipq_f32(even.hi, vmulq_n_f32(vaddq_f32(even.hi, next.hi), 0.5F));
        float32x4_t w[4] = {clamp01(a.val[0]), clamp01(a.val[1]), clamp01(b.val[0]),
                            clamp01(b.val[1])};
        for (int q = 0; q < 4; ++q) {
            if (g == 0) w[q] = mask(w[q], e.first[q]);
            if (g == groups - 1) w[q] = mask(w[q], e.last[q]);
            r.mass[q & 1] = vaddq_f32(r.mass[q & 1], w[q]);
            r.sum[q & 1] = vfmaq_f32(r.sum[q & 1], w[q], vld1q_f32(kOffsets.lane[g][q]));
        }
    }

    // [a1 .. a7, b0]: the right neighbours of a's samples when b follows a.
    static D8 shiftIn(const D8& a, const D8& b) {
        return {vextq_f32(a.lo, a.hi, 1), vextq_f32(a.hi, b.lo, 1)};
    }

    template <PixelFormat F>
    static RowSums row(const ChromaKey& key, const SampleRow& sr, const Strip& s, int groups,
                       int fast, const EdgeMasks& e) {
        const float32x4_t zero = vdupq_n_f32(0.0F);
        RowSums r{{zero, zero}, {zero, zero}};
        D8 even = fast > 0 ? load8<F>(key, sr, s.k0) : D8{zero, zero};
        for (int g = 0; g < groups; ++g) {
            const int k = s.k0 + 8 * g;
            D8 next;
            D8 following{zero, zero};
            if (g + 1 < fast) {  // the next group's weights are needed anyway: shift them in
                following = load8<F>(key, sr, k + 8);
                next = shiftIn(even, following);
            } else if (g < fast && g == groups - 1 && (s.o_end & 15) != 0) {
                // The last group without its last pixel: its odd pixels' neighbours are its
                // own samples 1 .. 7 (lane 7, pixel 15's, is masked off): no load.
                next = {vextq_f32(even.lo, even.hi, 1), vextq_f32(even.hi, even.hi, 1)};
            } else if (g < fast) {  // the last fast group: one more load, one sample on
                next = load8<F>(key, sr, k + 1);
            } else {
                float t[9];
                chroma_detail::edgeWeights(key, sr, k, s.samples, 9, t);
                even = {vld1q_f32(t), vld1q_f32(t + 4)};
                next = {vld1q_f32(t + 1), vld1q_f32(t + 5)};
            }
            group(even, next, g, groups, e, r);
            even = following;
        }
        return r;
    }

    // 4 floats folded to 2 in float, then widened to double.
    static float64x2_t fold(float32x4_t x) {
        return vcvt_f64_f32(vadd_f32(vget_low_f32(x), vget_high_f32(x)));
    }

    template <PixelFormat F>
    static StripSums strip(const FrameView& f, const ChromaKey& key, const Strip& s) {
        const int groups = (s.o_end + 15) / 16;
        // Groups whose loads (samples k .. k+8) stay inside the row take the fast path.
        const int room = s.samples - 9 - s.k0;
        const int fast = room < 0 ? 0 : (room / 8 + 1 < groups ? room / 8 + 1 : groups);
        const EdgeMasks e = edgeMasks(s, groups);
        float64x2_t mass = vdupq_n_f64(0.0);
        float64x2_t sum_o = vdupq_n_f64(0.0);
        float64x2_t sum_y = vdupq_n_f64(0.0);
        const int block = chroma_detail::blockRows(4 * groups);  // four quarters into one lane
        for (int y = s.y0; y < s.y1;) {
            // A block of rows summed in float, heights from its first row (chroma_kernels.hpp).
            const int yb = y;
            float32x4_t bm = vdupq_n_f32(0.0F);
            float32x4_t bo = vdupq_n_f32(0.0F);
            float32x4_t by = vdupq_n_f32(0.0F);
            for (int n = 0; n < block && y < s.y1; ++n) {
                const bool pair = chroma_detail::kPairedRows<F> && (y & 1) == 0 && y + 1 < s.y1;
                const SampleRow sr = chroma_detail::sampleRow<F>(f, y);
                const RowSums r = row<F>(key, sr, s, groups, fast, e);
                float32x4_t m = vaddq_f32(r.mass[0], r.mass[1]);
                float32x4_t o = vaddq_f32(r.sum[0], r.sum[1]);
                if (pair) {  // rows y and y + 1: twice the sums, at mean height y + 0.5
                    m = vaddq_f32(m, m);
                    o = vaddq_f32(o, o);
                }
                const float at = static_cast<float>(y - yb) + (pair ? 0.5F : 0.0F);
                bm = vaddq_f32(bm, m);
                bo = vaddq_f32(bo, o);
                by = vfmaq_n_f32(by, m, at);
                y += pair ? 2 : 1;
            }
            const float64x2_t bmd = fold(bm);
            mass = vaddq_f64(mass, bmd);
            sum_o = vaddq_f64(sum_o, fold(bo));
            sum_y = vaddq_f64(sum_y, vfmaq_n_f64(fold(by), bmd, static_cast<double>(yb)));
        }
        return {vaddvq_f64(mass), vaddvq_f64(sum_o), vaddvq_f64(sum_y)};
    }
};

}  // namespace

WindowMoments windowMomentsNeon(const FrameView& frame, const Rect& window, const ChromaKey& key) {
    return chroma_detail::dispatchFormat<Neon>(frame, window, key);
}

}  // namespace facebox

#endif  // __aarch64__
