// Small helpers on the basic types.
#include "pipeline/types.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <utility>

namespace facebox {

Rect centredWindow(Vec2 centre, int w, int h, int frame_width, int frame_height) {
    // The w integers nearest to cx start at floor(cx - (w - 1) / 2 + 0.5), computed in double
    // (exact for a float centre). A centre far outside the frame (a corrupt profile, a lost
    // prediction) gives an empty window, not a signed overflow; NaN gives an empty window too.
    // The floor is by truncation (every marker's windows pass here, a few times a frame, and
    // without SSE4.1 std::floor is a sequence of a dozen instructions).
    const auto edges = [](float c, int size, int limit) {
        const double v = static_cast<double>(c) - 0.5 * size + 1.0;
        if (!(v > -1.0e9 && v < 1.0e9)) {
            return v >= 1.0e9 ? std::pair<int, int>{limit, limit} : std::pair<int, int>{0, 0};
        }
        auto lo = static_cast<std::int64_t>(v);
        lo -= static_cast<double>(lo) > v ? 1 : 0;
        const std::int64_t hi = lo + size;
        const auto clampTo = [limit](std::int64_t x) {
            return static_cast<int>(x < 0 ? 0 : (x > limit ? limit : x));
        };
        return std::pair<int, int>{clampTo(lo), clampTo(hi)};
    };
    const auto [x0, x1] = edges(centre.x, w, frame_width);
    const auto [y0, y1] = edges(centre.y, h, frame_height);
    return Rect{x0, y0, x1, y1};
}

namespace {

// Rows [y0, y1) of one plane, bytes [b0, b1) of each: one hint per cache line. Hand-written
// (no library offers it): the compiler's builtin, PREFETCHT0 on x86 and PRFM PLDL1KEEP on arm.
// Always inlined: GCC finds a function that only prefetches free of side effects and deletes
// its calls (the hints then vanish without a word).
[[gnu::always_inline]] inline void prefetchRows(const std::uint8_t* plane, int stride, int y0,
                                                int y1, int b0, int b1) {
    constexpr std::uintptr_t kLine = 64;
    if (plane == nullptr || b1 <= b0) return;
    for (int y = y0; y < y1; ++y) {
        const std::uint8_t* const row = plane + static_cast<std::ptrdiff_t>(y) * stride;
        const std::uintptr_t last = reinterpret_cast<std::uintptr_t>(row + b1 - 1);
        for (std::uintptr_t a = reinterpret_cast<std::uintptr_t>(row + b0) & ~(kLine - 1);
             a <= last; a += kLine) {
            __builtin_prefetch(reinterpret_cast<const void*>(a), 0, 3);
        }
    }
}

}  // namespace

void prefetchWindow(const FrameView& frame, const Rect& r, bool chroma) {
    if (r.empty()) return;
    switch (frame.format) {
        case PixelFormat::Yuyv:  // luma and chroma interleaved: the same lines
            prefetchRows(frame.plane[0], frame.stride[0], r.y0, r.y1, 2 * r.x0, 2 * r.x1);
            return;
        case PixelFormat::Yuv422p:
        case PixelFormat::Yuv420p: {
            prefetchRows(frame.plane[0], frame.stride[0], r.y0, r.y1, r.x0, r.x1);
            if (!chroma) return;
            const bool half = frame.format == PixelFormat::Yuv420p;
            const int y0 = half ? r.y0 / 2 : r.y0;
            const int y1 = half ? (r.y1 + 1) / 2 : r.y1;
            for (int p = 1; p <= 2; ++p) {
                prefetchRows(frame.plane[p], frame.stride[p], y0, y1, r.x0 / 2, (r.x1 + 1) / 2);
            }
            return;
        }
        case PixelFormat::Nv12:
            prefetchRows(frame.plane[0], frame.stride[0], r.y0, r.y1, r.x0, r.x1);
            if (chroma) {
                prefetchRows(frame.plane[1], frame.stride[1], r.y0 / 2, (r.y1 + 1) / 2,
                             2 * (r.x0 / 2), 2 * ((r.x1 + 1) / 2));
            }
            return;
    }
}

void WarmRows::add(const Rect& r, int row_step) {
    if (r.empty() || n_ == kCapacity) return;
    items_[n_++] = Item{r, row_step < 1 ? 1 : row_step};
}

std::uint32_t WarmRows::warm(const FrameView& frame) const {
    constexpr int kLine = 64;
    const int bpp = frame.format == PixelFormat::Yuyv ? 2 : 1;  // luma bytes a pixel apart
    std::uint32_t sum = 0;
    for (std::size_t i = 0; i < n_; ++i) {
        const Rect& r = items_[i].r;
        for (int y = r.y0; y < r.y1; y += items_[i].step) {
            const std::uint8_t* const row =
                frame.plane[0] + static_cast<std::ptrdiff_t>(y) * frame.stride[0];
            // One byte a line: the first byte of the row's span, then each line boundary.
            const std::uint8_t* const first = row + bpp * r.x0;
            const std::uint8_t* const end = row + bpp * r.x1;
            sum += *first;
            const auto misalign = static_cast<int>(reinterpret_cast<std::uintptr_t>(first) % kLine);
            for (const std::uint8_t* q = first + (kLine - misalign); q < end; q += kLine) sum += *q;
        }
    }
    return sum;
}

}  // namespace facebox
