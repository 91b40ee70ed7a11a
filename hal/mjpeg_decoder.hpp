// MJPEG frames (what UVC cameras send at sizes their USB bandwidth cannot carry as YUYV)
// decoded with libjpeg-turbo's TurboJPEG API straight into Y/U/V planes: no RGB step, the
// pipeline keys on the chroma planes as they come out of the JPEG.
//
// Output, by the JPEG's chroma subsampling:
//   4:2:2 -> Yuv422p and 4:2:0 -> Yuv420p, decoded in place (the common UVC cases);
//   4:4:4 -> Yuv422p, chroma filtered [1 2 1]/4 onto the even pixels (co-sited, as YUYV);
//   grey  -> Yuv420p with neutral chroma (no markers will key, but the frame is real);
//   4:4:0, 4:1:1 and non-YCbCr JPEGs -> MjpegStatus::Unsupported (no webcam we know sends them).
// JFIF is full range (Y, Cb, Cr in 0..255); the pipeline's FrameView contract is BT.601
// limited range, so by default the planes are rescaled through a lookup table (Y 16..235,
// C 16..240). Turn that off only for a camera known to put limited-range data in its JPEGs.
//
// Chroma siting: JPEG puts a 4:2:x chroma sample centred between its two pixels; the tracker
// takes chroma as co-sited with the even pixel (BT.601/MPEG-2, what YUYV cameras do). So with
// MJPEG, keyed marker centroids come out a constant 0.5 px to the left (x only: 4:2:0 rows
// are replicated, which matches JPEG's vertical centring). That is harmless: the solve works
// on offsets from the rest pose, which is captured with the same camera and format.
//
// Corrupt frames: a JPEG without SOI/EOI markers (truncated mid-transfer, the usual USB
// failure) or one libjpeg-turbo fails on fatally is MjpegStatus::Corrupt: counted and skipped.
// libjpeg-turbo *warnings* on a complete JPEG (some cameras' frames always carry
// "extraneous bytes before marker") are accepted and only counted. After a fatal error the
// TurboJPEG handle is replaced (libjpeg-turbo 2.1 leaves it unusable after a failed header).
//
// Memory: the caller owns the output storage (one per frame slot); it is sized on the first
// frame of a resolution and never again, so decoding allocates nothing per frame.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "pipeline/types.hpp"

namespace facebox {

enum class MjpegStatus { Ok, Corrupt, Unsupported };

// Larger JPEGs are Corrupt (a damaged header, found by tests/fuzz fuzz_mjpeg): decoding one
// would size the planes from it, gigabytes. UVC cameras send at most 4096 a side.
inline constexpr int kMaxJpegSide = 8192;

struct MjpegOptions {
    bool full_range = true;  // JFIF data: rescale to BT.601 limited range
};

class MjpegDecoder {
  public:
    explicit MjpegDecoder(MjpegOptions options = {});
    ~MjpegDecoder();
    MjpegDecoder(const MjpegDecoder&) = delete;
    MjpegDecoder& operator=(const MjpegDecoder&) = delete;

    // Decodes one JPEG into `storage` and points `out` at it (format, size, planes, strides;
    // timestamp and sequence are left to the caller). On failure `out` is untouched.
    MjpegStatus decode(const std::uint8_t* data, std::size_t size,
                       std::vector<std::uint8_t>& storage, FrameView& out);

    // Why the last decode failed (or its last warning).
    [[nodiscard]] const std::string& lastError() const { return error_; }
    [[nodiscard]] std::uint64_t warnings() const { return warnings_; }

  private:
    MjpegStatus fail(MjpegStatus status, std::string message);
    MjpegStatus decodePlanes(const std::uint8_t* data, std::size_t size, std::uint8_t** planes,
                             int* strides, int width, int height);
    void resetHandle();
    void rescaleToLimited(std::uint8_t* data, std::size_t luma, std::size_t total) const;

    MjpegOptions options_;
    void* handle_ = nullptr;             // tjhandle
    std::vector<std::uint8_t> scratch_;  // 4:4:4 chroma before filtering (sized once)
    std::uint8_t luma_lut_[256] = {};
    std::uint8_t chroma_lut_[256] = {};
    std::string error_;
    std::uint64_t warnings_ = 0;
};

// True if the bytes start with SOI and end (after trailing zero padding) with EOI.
bool jpegLooksComplete(const std::uint8_t* data, std::size_t size);

}  // namespace facebox
