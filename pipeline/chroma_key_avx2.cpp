// AVX2 window-moments kernel (x86-64, picked at run time when the CPU has AVX2 and FMA).
// Built with -mavx2 -mfma -ffp-contract=off on this file only; the structure shared with the
// other kernels is described in chroma_kernels.hpp. A group is 8 chroma samples, 16 pixels.
// FMA is used for the sums only, never for the weights (they must equal the reference's).
#if defined(__x86_64__)

#include <immintrin.h>

#include "pipeline/chroma_kernels.hpp"

namespace facebox {
namespace {

using chroma_detail::SampleRow;
using chroma_detail::Strip;
using chroma_detail::StripSums;

struct Avx2 {
    // Unclamped weights of 8 samples, in the reference's operation order: (a*u + b*v) + c.
    static __m256 weight8(const ChromaKey& key, __m256i u, __m256i v) {
        const __m256 au = _mm256_mul_ps(_mm256_set1_ps(key.a), _mm256_cvtepi32_ps(u));
        const __m256 bv = _mm256_mul_ps(_mm256_set1_ps(key.b), _mm256_cvtepi32_ps(v));
        return _mm256_add_ps(_mm256_add_ps(au, bv), _mm256_set1_ps(key.c));
    }

    // D of samples k .. k+7 of a row; all of them must exist.
    template <PixelFormat F>
    static __m256 load8(const ChromaKey& key, const SampleRow& row, std::ptrdiff_t k) {
        if constexpr (F == PixelFormat::Yuyv) {
            // One 32-bit lane per pixel pair: Y0 | U << 8 | Y1 << 16 | V << 24.
            const __m256i p =
                _mm256_loadu_si256(reinterpret_cast<const __m256i*>(row.u - 1 + 4 * k));
            return weight8(key, _mm256_and_si256(_mm256_srli_epi32(p, 8), _mm256_set1_epi32(0xFF)),
                           _mm256_srli_epi32(p, 24));
        } else if constexpr (F == PixelFormat::Nv12) {
            // One 16-bit lane per sample: U | V << 8.
            const __m256i p = _mm256_cvtepu16_epi32(
                _mm_loadu_si128(reinterpret_cast<const __m128i*>(row.u + 2 * k)));
            return weight8(key, _mm256_and_si256(p, _mm256_set1_epi32(0xFF)),
                           _mm256_srli_epi32(p, 8));
        } else {
            return weight8(
                key,
                _mm256_cvtepu8_epi32(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(row.u + k))),
                _mm256_cvtepu8_epi32(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(row.v + k))));
        }
    }

    // Pixel offsets o of the lanes of group g, as the unpacks leave them: unpacklo/hi
    // interleave within 128-bit halves, so the lo vector holds pixels {0-3, 8-11} of a group
    // and the hi vector {4-7, 12-15}. The sums do not care, as long as each weight meets its
    // own offset. A table, so that the FMAs take them straight from memory.
    struct Offsets {
        alignas(32) float lane[chroma_detail::kStripSamples / 8][2][8];
    };
    static constexpr Offsets kOffsets = [] {
        Offsets t{};
        for (int g = 0; g < chroma_detail::kStripSamples / 8; ++g) {
            for (int j = 0; j < 8; ++j) {
                t.lane[g][0][j] = static_cast<float>(16 * g + (j < 4 ? j : j + 4));
                t.lane[g][1][j] = static_cast<float>(16 * g + (j < 4 ? j + 4 : j + 8));
            }
        }
        return t;
    }();

    // Lanes of the first and the last group of a strip row that lie inside the window (the
    // same for every row, so computed once per strip).
    struct EdgeMasks {
        __m256 first_lo, first_hi, last_lo, last_hi;
    };

    static EdgeMasks edgeMasks(const Strip& s, int groups) {
        const __m256 begin = _mm256_set1_ps(static_cast<float>(s.o_begin));
        const __m256 end = _mm256_set1_ps(static_cast<float>(s.o_end));
        const auto inside = [&](int g, int half) {
            const __m256 o = _mm256_load_ps(kOffsets.lane[g][half]);
            return _mm256_and_ps(_mm256_cmp_ps(o, begin, _CMP_GE_OQ),
                                 _mm256_cmp_ps(o, end, _CMP_LT_OQ));
        };
        return {inside(0, 0), inside(0, 1), inside(groups - 1, 0), inside(groups - 1, 1)};
    }

    // Float sums of one row.
    struct RowSums {
        __m256 mass_lo, mass_hi, sum_lo, sum_hi;
    };

    static __m256 clamp01(__m256 w) {
        return _mm256_min_ps(_mm256_max_ps(w, _mm256_setzero_ps()), _mm256_set1_ps(1.0F));
    }

    // One group of 16 pixels from D of its samples (even) and of their right neighbours (next).
    static void group(__m256 even, __m256 next, int g, int groups, const EdgeMasks& e, RowSums& r) {
        const __m256 odd = _mm256_mul_ps(_mm256_set1_ps(0.5F), _mm256_add_ps(even, next));
        __m256 w_lo = clamp01(_mm256_unpacklo_ps(even, odd));
        __m256 w_hi = clamp01(_mm256_unpackhi_ps(even, odd));
        if (g == 0) {
            w_lo = _mm256_and_ps(w_lo, e.first_lo);
            w_hi = _mm256_and_ps(w_hi, e.first_hi);
        }
        if (g == groups - 1) {
            w_lo = _mm256_and_ps(w_lo, e.last_lo);
            w_hi = _mm256_and_ps(w_hi, e.last_hi);
        }
        r.mass_lo = _mm256_add_ps(r.mass_lo, w_lo);
        r.mass_hi = _mm256_add_ps(r.mass_hi, w_hi);
        r.sum_lo = _mm256_fmadd_ps(w_lo, _mm256_load_ps(kOffsets.lane[g][0]), r.sum_lo);
        r.sum_hi = _mm256_fmadd_ps(w_hi, _mm256_load_ps(kOffsets.lane[g][1]), r.sum_hi);
    }

    // [a1 .. a7, b0]: the right neighbours of a's samples when b follows a.
    static __m256 shiftIn(__m256 a, __m256 b) {
        const __m256i mid = _mm256_castps_si256(_mm256_permute2f128_ps(a, b, 0x21));
        return _mm256_castsi256_ps(_mm256_alignr_epi8(mid, _mm256_castps_si256(a), 4));
    }

    template <PixelFormat F>
    static RowSums row(const ChromaKey& key, const SampleRow& sr, const Strip& s, int groups,
                       int fast, const EdgeMasks& e) {
        RowSums r{_mm256_setzero_ps(), _mm256_setzero_ps(), _mm256_setzero_ps(),
                  _mm256_setzero_ps()};
        __m256 even = fast > 0 ? load8<F>(key, sr, s.k0) : _mm256_setzero_ps();
        for (int g = 0; g < groups; ++g) {
            const int k = s.k0 + 8 * g;
            __m256 next;
            __m256 following = _mm256_setzero_ps();
            if (g + 1 < fast) {  // the next group's weights are needed anyway: shift them in
                following = load8<F>(key, sr, k + 8);
                next = shiftIn(even, following);
            } else if (g < fast && g == groups - 1 && (s.o_end & 15) != 0) {
                // The last group without its last pixel: its odd pixels' neighbours are its
                // own samples 1 .. 7 (lane 7, pixel 15's, is masked off): no load.
                next = _mm256_permutevar8x32_ps(even, _mm256_setr_epi32(1, 2, 3, 4, 5, 6, 7, 7));
            } else if (g < fast) {  // the last fast group: one more load, one sample on
                next = load8<F>(key, sr, k + 1);
            } else {
                float t[9];
                chroma_detail::edgeWeights(key, sr, k, s.samples, 9, t);
                even = _mm256_loadu_ps(t);
                next = _mm256_loadu_ps(t + 1);
            }
            group(even, next, g, groups, e, r);
            even = following;
        }
        return r;
    }

    // 8 floats folded to 4 in float, then widened to double.
    static __m256d fold(__m256 x) {
        return _mm256_cvtps_pd(_mm_add_ps(_mm256_castps256_ps128(x), _mm256_extractf128_ps(x, 1)));
    }

    static double sum4(__m256d x) {
        const __m128d t = _mm_add_pd(_mm256_castpd256_pd128(x), _mm256_extractf128_pd(x, 1));
        return _mm_cvtsd_f64(_mm_add_sd(t, _mm_unpackhi_pd(t, t)));
    }

    template <PixelFormat F>
    static StripSums strip(const FrameView& f, const ChromaKey& key, const Strip& s) {
        const int groups = (s.o_end + 15) / 16;
        // Groups whose loads (samples k .. k+8) stay inside the row take the fast path.
        const int room = s.samples - 9 - s.k0;
        const int fast = room < 0 ? 0 : (room / 8 + 1 < groups ? room / 8 + 1 : groups);
        const EdgeMasks e = edgeMasks(s, groups);
        __m256d mass = _mm256_setzero_pd();
        __m256d sum_o = _mm256_setzero_pd();
        __m256d sum_y = _mm256_setzero_pd();
        const int block = chroma_detail::blockRows(2 * groups);  // lo and hi into one lane
        for (int y = s.y0; y < s.y1;) {
            // A block of rows summed in float, heights from its first row (chroma_kernels.hpp).
            const int yb = y;
            __m256 bm = _mm256_setzero_ps();
            __m256 bo = _mm256_setzero_ps();
            __m256 by = _mm256_setzero_ps();
            for (int n = 0; n < block && y < s.y1; ++n) {
                const bool pair = chroma_detail::kPairedRows<F> && (y & 1) == 0 && y + 1 < s.y1;
                const SampleRow sr = chroma_detail::sampleRow<F>(f, y);
                const RowSums r = row<F>(key, sr, s, groups, fast, e);
                __m256 m = _mm256_add_ps(r.mass_lo, r.mass_hi);
                __m256 o = _mm256_add_ps(r.sum_lo, r.sum_hi);
                if (pair) {  // rows y and y + 1: twice the sums, at mean height y + 0.5
                    m = _mm256_add_ps(m, m);
                    o = _mm256_add_ps(o, o);
                }
                const float at = static_cast<float>(y - yb) + (pair ? 0.5F : 0.0F);
                bm = _mm256_add_ps(bm, m);
                bo = _mm256_add_ps(bo, o);
                by = _mm256_fmadd_ps(_mm256_set1_ps(at), m, by);
                y += pair ? 2 : 1;
            }
            const __m256d bmd = fold(bm);
            mass = _mm256_add_pd(mass, bmd);
            sum_o = _mm256_add_pd(sum_o, fold(bo));
            sum_y = _mm256_add_pd(sum_y, _mm256_fmadd_pd(_mm256_set1_pd(yb), bmd, fold(by)));
        }
        return {sum4(mass), sum4(sum_o), sum4(sum_y)};
    }
};

}  // namespace

WindowMoments windowMomentsAvx2(const FrameView& frame, const Rect& window, const ChromaKey& key) {
    return chroma_detail::dispatchFormat<Avx2>(frame, window, key);
}

}  // namespace facebox

#endif  // __x86_64__
