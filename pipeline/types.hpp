// Basic value types shared by every pipeline stage: 2-D points, frame views over camera
// buffers, and the per-frame result records. Pure data, no I/O, no allocation on use.
//
// Pixel coordinate convention (used everywhere in facebox): the centre of pixel (col, row) is
// at (x, y) = (col, row); x grows to the right, y grows downwards. A marker centroid is in the
// same units, sub-pixel.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>

namespace facebox {

struct Vec2 {
    float x = 0.0F;
    float y = 0.0F;
};

inline Vec2 operator+(Vec2 a, Vec2 b) { return {a.x + b.x, a.y + b.y}; }
inline Vec2 operator-(Vec2 a, Vec2 b) { return {a.x - b.x, a.y - b.y}; }
inline Vec2 operator*(float s, Vec2 a) { return {s * a.x, s * a.y}; }

enum class MarkerColor : std::uint8_t { Blue, Green };

// Layouts the camera backends deliver. All are BT.601 limited range (Y 16..235, Cb/Cr 16..240).
//  Yuyv     packed 4:2:2, one plane: Y0 U Y1 V per pixel pair (UVC's native format).
//  Yuv422p  planar 4:2:2: Y plane, U and V planes of width/2 x height (libjpeg-turbo output).
//  Yuv420p  planar 4:2:0: U and V planes of width/2 x height/2 (libjpeg-turbo, libcamera).
//  Nv12     Y plane, then one interleaved UV plane of width/2 x height/2 pairs (libcamera).
enum class PixelFormat : std::uint8_t { Yuyv, Yuv422p, Yuv420p, Nv12 };

// A non-owning view of one camera frame. plane[0] is the packed frame (Yuyv) or the Y plane;
// plane[1]/plane[2] are U and V (planar) or plane[1] is UV (Nv12). Strides are in bytes.
struct FrameView {
    PixelFormat format = PixelFormat::Yuyv;
    int width = 0;
    int height = 0;
    const std::uint8_t* plane[3] = {nullptr, nullptr, nullptr};
    int stride[3] = {0, 0, 0};
    std::int64_t timestamp_ns = 0;  // capture time (kernel timestamp for live cameras)
    std::uint64_t sequence = 0;     // frame number from the source, 0-based
};

// An axis-aligned pixel rectangle [x0, x1) x [y0, y1).
struct Rect {
    int x0 = 0;
    int y0 = 0;
    int x1 = 0;
    int y1 = 0;
    [[nodiscard]] bool empty() const { return x1 <= x0 || y1 <= y0; }
    [[nodiscard]] int width() const { return x1 - x0; }
    [[nodiscard]] int height() const { return y1 - y0; }
    friend bool operator==(const Rect&, const Rect&) = default;
};

// Search window of a given size centred on a (sub-pixel) point, clipped to the frame.
// A w-wide window centred on cx covers the w pixel centres nearest to cx.
Rect centredWindow(Vec2 centre, int w, int h, int frame_width, int frame_height);

// Hints the CPU to fetch a window's lines of a frame into the caches (the luma, and with
// `chroma` the chroma too, in whatever planes the format keeps them): a camera's frame is in
// memory, not in the caches, and a window read later then does not wait for them. Reads
// nothing and never faults; `r` must lie inside the frame.
void prefetchWindow(const FrameView& frame, const Rect& r, bool chroma);

// Rows of a frame's luma about to be read by code that reads them a row at a time with work
// in between (the eyes'): warm() reads one byte of each of their cache lines first, loads
// that do not depend on each other, so the CPU has many misses in flight at once instead of
// waiting for each row in turn. (Prefetch hints issued while the markers were tracked did
// not help: docs/PERFORMANCE.md.) Fixed capacity, allocation-free.
class WarmRows {
public:
    static constexpr std::size_t kCapacity = 8;
    void clear() { n_ = 0; }
    // Rows r.y0, r.y0 + row_step, ... of r, which must lie inside the frame (nothing if r is
    // empty or the set is full).
    void add(const Rect& r, int row_step);
    // Reads them; returns a sum of the bytes read (for the caller to keep, so the loads stay).
    [[nodiscard]] std::uint32_t warm(const FrameView& frame) const;
    [[nodiscard]] std::size_t size() const { return n_; }
    [[nodiscard]] Rect rect(std::size_t i) const { return items_[i].r; }
    [[nodiscard]] int step(std::size_t i) const { return items_[i].step; }

private:
    struct Item {
        Rect r;
        int step = 1;
    };
    Item items_[kCapacity];
    std::size_t n_ = 0;
};

}  // namespace facebox
