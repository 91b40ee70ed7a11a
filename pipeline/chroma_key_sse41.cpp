// SSE4.1 window-moments kernel (x86-64 CPUs without AVX2, picked at run time).
// Built with -msse4.1 -ffp-contract=off on this file only; the structure shared with the
// other kernels is described in chroma_kernels.hpp. A group is 4 chroma samples, 8 pixels.
// SSE4.1 (not SSE2) for the u8/u16 -> u32 widening loads.
#if defined(__x86_64__)

#include <smmintrin.h>

#include <cstring>

#include "pipeline/chroma_kernels.hpp"

namespace facebox {
namespace {

using chroma_detail::SampleRow;
using chroma_detail::Strip;
using chroma_detail::StripSums;

struct Sse41 {
    // Unclamped weights of 4 samples, in the reference's operation order: (a*u + b*v) + c.
    static __m128 weight4(const ChromaKey& key, __m128i u, __m128i v) {
        const __m128 au = _mm_mul_ps(_mm_set1_ps(key.a), _mm_cvtepi32_ps(u));
        const __m128 bv = _mm_mul_ps(_mm_set1_ps(key.b), _mm_cvtepi32_ps(v));
        return _mm_add_ps(_mm_add_ps(au, bv), _mm_set1_ps(key.c));
    }

    static __m128i load4Bytes(const std::uint8_t* p) {
        std::int32_t x = 0;
        std::memcpy(&x, p, sizeof x);
        return _mm_cvtepu8_epi32(_mm_cvtsi32_si128(x));
    }

    // D of samples k .. k+3 of a row; all of them must exist.
    template <PixelFormat F>
    static __m128 load4(const ChromaKey& key, const SampleRow& row, std::ptrdiff_t k) {
        if constexpr (F == PixelFormat::Yuyv) {
            // One 32-bit lane per pixel pair: Y0 | U << 8 | Y1 << 16 | V << 24.
            const __m128i p = _mm_loadu_si128(reinterpret_cast<const __m128i*>(row.u - 1 + 4 * k));
            return weight4(key, _mm_and_si128(_mm_srli_epi32(p, 8), _mm_set1_epi32(0xFF)),
                           _mm_srli_epi32(p, 24));
        } else if constexpr (F == PixelFormat::Nv12) {
            // One 16-bit lane per sample: U | V << 8.
            const __m128i p = _mm_cvtepu16_epi32(
                _mm_loadl_epi64(reinterpret_cast<const __m128i*>(row.u + 2 * k)));
            return weight4(key, _mm_and_si128(p, _mm_set1_epi32(0xFF)), _mm_srli_epi32(p, 8));
        } else {
            return weight4(key, load4Bytes(row.u + k), load4Bytes(row.v + k));
        }
    }

    // Pixel offsets o of the lanes of group g: unpacklo gives pixels 0-3, unpackhi 4-7.
    // A table, so that the multiplies take them straight from memory.
    struct Offsets {
        alignas(16) float lane[chroma_detail::kStripSamples / 4][2][4];
    };
    static constexpr Offsets kOffsets = [] {
        Offsets t{};
        for (int g = 0; g < chroma_detail::kStripSamples / 4; ++g) {
            for (int j = 0; j < 8; ++j) t.lane[g][j / 4][j % 4] = static_cast<float>(8 * g + j);
        }
        return t;
    }();

    // Lanes of the first and the last group of a strip row that lie inside the window (the
    // same for every row, so computed once per strip).
    struct EdgeMasks {
        __m128 first_lo, first_hi, last_lo, last_hi;
    };

    static EdgeMasks edgeMasks(const Strip& s, int groups) {
        const __m128 begin = _mm_set1_ps(static_cast<float>(s.o_begin));
        const __m128 end = _mm_set1_ps(static_cast<float>(s.o_end));
        const auto inside = [&](int g, int half) {
            const __m128 o = _mm_load_ps(kOffsets.lane[g][half]);
            return _mm_and_ps(_mm_cmpge_ps(o, begin), _mm_cmplt_ps(o, end));
        };
        return {inside(0, 0), inside(0, 1), inside(groups - 1, 0), inside(groups - 1, 1)};
    }

    // Float sums of one row.
    struct RowSums {
        __m128 mass_lo, mass_hi, sum_lo, sum_hi;
    };

    static __m128 clamp01(__m128 w) {
        return _mm_min_ps(_mm_max_ps(w, _mm_setzero_ps()), _mm_set1_ps(1.0F));
    }

    // One group of 8 pixels from D of its samples (even) and of their right neighbours (next).
    static void group(__m128 even, __m128 next, int g, int groups, const EdgeMasks& e, RowSums& r) {
        const __m128 odd = _mm_mul_ps(_mm_set1_ps(0.5F), _mm_add_ps(even, next));
        __m128 w_lo = clamp01(_mm_unpacklo_ps(even, odd));
        __m128 w_hi = clamp01(_mm_unpackhi_ps(even, odd));
        if (g == 0) {
            w_lo = _mm_and_ps(w_lo, e.first_lo);
            w_hi = _mm_and_ps(w_hi, e.first_hi);
        }
        if (g == groups - 1) {
            w_lo = _mm_and_ps(w_lo, e.last_lo);
            w_hi = _mm_and_ps(w_hi, e.last_hi);
        }
        r.mass_lo = _mm_add_ps(r.mass_lo, w_lo);
        r.mass_hi = _mm_add_ps(r.mass_hi, w_hi);
        r.sum_lo = _mm_add_ps(r.sum_lo, _mm_mul_ps(w_lo, _mm_load_ps(kOffsets.lane[g][0])));
        r.sum_hi = _mm_add_ps(r.sum_hi, _mm_mul_ps(w_hi, _mm_load_ps(kOffsets.lane[g][1])));
    }

    // [a1, a2, a3, b0]: the right neighbours of a's samples when b follows a.
    static __m128 shiftIn(__m128 a, __m128 b) {
        return _mm_castsi128_ps(_mm_alignr_epi8(_mm_castps_si128(b), _mm_castps_si128(a), 4));
    }

    template <PixelFormat F>
    static RowSums row(const ChromaKey& key, const SampleRow& sr, const Strip& s, int groups,
                       int fast, const EdgeMasks& e) {
        RowSums r{_mm_setzero_ps(), _mm_setzero_ps(), _mm_setzero_ps(), _mm_setzero_ps()};
        __m128 even = fast > 0 ? load4<F>(key, sr, s.k0) : _mm_setzero_ps();
        for (int g = 0; g < groups; ++g) {
            const int k = s.k0 + 4 * g;
            __m128 next;
            __m128 following = _mm_setzero_ps();
            if (g + 1 < fast) {  // the next group's weights are needed anyway: shift them in
                following = load4<F>(key, sr, k + 4);
                next = shiftIn(even, following);
            } else if (g < fast && g == groups - 1 && (s.o_end & 7) != 0) {
                // The last group without its last pixel: its odd pixels' neighbours are its
                // own samples 1 .. 3 (lane 3, pixel 7's, is masked off): no load.
                next = _mm_shuffle_ps(even, even, _MM_SHUFFLE(3, 3, 2, 1));
            } else if (g < fast) {  // the last fast group: one more load, one sample on
                next = load4<F>(key, sr, k + 1);
            } else {
                float t[5];
                chroma_detail::edgeWeights(key, sr, k, s.samples, 5, t);
                even = _mm_loadu_ps(t);
                next = _mm_loadu_ps(t + 1);
            }
            group(even, next, g, groups, e, r);
            even = following;
        }
        return r;
    }

    // 4 floats folded to 2 in float, then widened to double.
    static __m128d fold(__m128 x) { return _mm_cvtps_pd(_mm_add_ps(x, _mm_movehl_ps(x, x))); }

    static double sum2(__m128d x) { return _mm_cvtsd_f64(_mm_add_sd(x, _mm_unpackhi_pd(x, x))); }

    template <PixelFormat F>
    static StripSums strip(const FrameView& f, const ChromaKey& key, const Strip& s) {
        const int groups = (s.o_end + 7) / 8;
        // Groups whose loads (samples k .. k+4) stay inside the row take the fast path.
        const int room = s.samples - 5 - s.k0;
        const int fast = room < 0 ? 0 : (room / 4 + 1 < groups ? room / 4 + 1 : groups);
        const EdgeMasks e = edgeMasks(s, groups);
        __m128d mass = _mm_setzero_pd();
        __m128d sum_o = _mm_setzero_pd();
        __m128d sum_y = _mm_setzero_pd();
        const int block = chroma_detail::blockRows(2 * groups);  // lo and hi into one lane
        for (int y = s.y0; y < s.y1;) {
            // A block of rows summed in float, heights from its first row (chroma_kernels.hpp).
            const int yb = y;
            __m128 bm = _mm_setzero_ps();
            __m128 bo = _mm_setzero_ps();
            __m128 by = _mm_setzero_ps();
            for (int n = 0; n < block && y < s.y1; ++n) {
                const bool pair = chroma_detail::kPairedRows<F> && (y & 1) == 0 && y + 1 < s.y1;
                const SampleRow sr = chroma_detail::sampleRow<F>(f, y);
                const RowSums r = row<F>(key, sr, s, groups, fast, e);
                __m128 m = _mm_add_ps(r.mass_lo, r.mass_hi);
                __m128 o = _mm_add_ps(r.sum_lo, r.sum_hi);
                if (pair) {  // rows y and y + 1: twice the sums, at mean height y + 0.5
                    m = _mm_add_ps(m, m);
                    o = _mm_add_ps(o, o);
                }
                const float at = static_cast<float>(y - yb) + (pair ? 0.5F : 0.0F);
                bm = _mm_add_ps(bm, m);
                bo = _mm_add_ps(bo, o);
                by = _mm_add_ps(by, _mm_mul_ps(_mm_set1_ps(at), m));
                y += pair ? 2 : 1;
            }
            const __m128d bmd = fold(bm);
            mass = _mm_add_pd(mass, bmd);
            sum_o = _mm_add_pd(sum_o, fold(bo));
            sum_y = _mm_add_pd(sum_y, _mm_add_pd(_mm_mul_pd(_mm_set1_pd(yb), bmd), fold(by)));
        }
        return {sum2(mass), sum2(sum_o), sum2(sum_y)};
    }
};

}  // namespace

WindowMoments windowMomentsSse41(const FrameView& frame, const Rect& window, const ChromaKey& key) {
    return chroma_detail::dispatchFormat<Sse41>(frame, window, key);
}

}  // namespace facebox

#endif  // __x86_64__
