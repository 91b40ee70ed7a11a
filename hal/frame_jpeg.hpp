// A camera frame scaled down and encoded as JPEG: the two steps the status page's preview
// (firmware-app/net/preview) and a take's reference video (firmware-app/storage/
// reference_video) share, so there is one scaler and one TurboJPEG wrapper.
//
// FrameScaler: any PixelFormat -> an NV12 grid (Y plane + interleaved UV at half size) of an
// even size, still BT.601 limited range. Luma is area-averaged, chroma scaled bilinearly
// straight from the source's chroma (never converted to RGB at full size). Cost at 1280x720
// YUYV -> 640x360: ~0.24 ms of CPU (YUYV split + scaling; bench/bench_video.cpp, a loaded
// 2-core VM), and encodeNv12 at quality 80 ~0.33 ms: 0.57 ms a frame, against 0.76 ms through
// BGR.
//
// JpegEncoder: libjpeg-turbo's TurboJPEG, 4:2:0, fast DCT, into a buffer sized once for the
// worst case (tjBufSize), so encoding allocates only when the picture grows. Two inputs:
// packed BGR (the preview draws its overlay on BGR), or an NV12 grid, which skips the RGB
// round trip: expanded to JFIF's full range (Y 16..235 -> 0..255, C 16..240 -> 0..255) and
// handed to libjpeg as planes.
//
// One object per thread; neither is reentrant (both reuse their buffers).
#pragma once

#include <cstdint>
#include <memory>
#include <span>

#include "pipeline/types.hpp"

namespace facebox {

// An NV12 picture in someone else's buffers.
struct Nv12View {
    const std::uint8_t* y = nullptr;
    const std::uint8_t* uv = nullptr;
    int y_stride = 0;
    int uv_stride = 0;
    int width = 0;   // even
    int height = 0;  // even
};

// Whether `frame` has the planes its format needs (YUYV also whole pixel pairs).
bool usableFrame(const FrameView& frame);

// Height of a picture `out_width` wide with `frame`'s aspect: round(height * out_width / width),
// and with `even`, rounded to the nearest even number (at least 2).
int scaledHeight(int width, int height, int out_width, bool even);

class FrameScaler {
  public:
    FrameScaler();
    ~FrameScaler();
    FrameScaler(const FrameScaler&) = delete;
    FrameScaler& operator=(const FrameScaler&) = delete;

    // `frame` (usableFrame) scaled to out_width x out_height (both even). The view points
    // into the scaler's buffers and is valid until the next call.
    Nv12View scale(const FrameView& frame, int out_width, int out_height);

  private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

class JpegEncoder {
  public:
    // quality 1..100 (clamped). Throws std::runtime_error if TurboJPEG cannot start.
    explicit JpegEncoder(int quality);
    ~JpegEncoder();
    JpegEncoder(const JpegEncoder&) = delete;
    JpegEncoder& operator=(const JpegEncoder&) = delete;

    // The JPEG, in the encoder's buffer (valid until the next call); empty on failure.
    std::span<const std::uint8_t> encodeBgr(const std::uint8_t* bgr, int stride, int width,
                                            int height);
    // The top-left width x height (even) of `picture`, full range, as JPEG.
    std::span<const std::uint8_t> encodeNv12(const Nv12View& picture, int width, int height);

    [[nodiscard]] int quality() const;

  private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace facebox
