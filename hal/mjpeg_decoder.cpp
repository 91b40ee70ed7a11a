// MJPEG -> planar YUV with libjpeg-turbo (see mjpeg_decoder.hpp for formats, range, siting).
#include "hal/mjpeg_decoder.hpp"
#include "pipeline/limits.hpp"

#include <turbojpeg.h>

#include <cmath>
#include <cstring>

namespace facebox {

bool jpegLooksComplete(const std::uint8_t* data, std::size_t size) {
    if (data == nullptr || size < 4 || data[0] != 0xFF || data[1] != 0xD8) return false;
    // UVC payloads are often padded with zeros after the image.
    while (size > 2 && data[size - 1] == 0x00) --size;
    return data[size - 2] == 0xFF && data[size - 1] == 0xD9;
}

MjpegDecoder::MjpegDecoder(MjpegOptions options) : options_(options) {
    handle_ = tjInitDecompress();
    for (int v = 0; v < 256; ++v) {
        luma_lut_[v] = static_cast<std::uint8_t>(std::lround(16.0 + v * 219.0 / 255.0));
        chroma_lut_[v] = static_cast<std::uint8_t>(std::lround(128.0 + (v - 128) * 224.0 / 255.0));
    }
}

MjpegDecoder::~MjpegDecoder() {
    if (handle_ != nullptr) tjDestroy(handle_);
}

MjpegStatus MjpegDecoder::fail(MjpegStatus status, std::string message) {
    error_ = std::move(message);
    return status;
}

MjpegStatus MjpegDecoder::decodePlanes(const std::uint8_t* data, std::size_t size,
                                       std::uint8_t** planes, int* strides, int width, int height) {
    if (tjDecompressToYUVPlanes(handle_, data, static_cast<unsigned long>(size), planes, width,
                                strides, height, 0) == 0) {
        return MjpegStatus::Ok;
    }
    if (tjGetErrorCode(handle_) == TJERR_WARNING) {
        // The image is complete (EOI checked) and decoded; the warning is a camera quirk.
        ++warnings_;
        error_ = tjGetErrorStr2(handle_);
        return MjpegStatus::Ok;
    }
    const std::string why = tjGetErrorStr2(handle_);
    resetHandle();
    return fail(MjpegStatus::Corrupt, "corrupt JPEG: " + why);
}

void MjpegDecoder::resetHandle() {
    // libjpeg-turbo 2.1 leaves a handle whose tjDecompressHeader3() failed fatally stuck in
    // the middle of the header: every later frame fails with the same error. A fresh handle
    // after a fatal error (rare: corrupt frames only) keeps the next good frame decoding.
    if (handle_ != nullptr) tjDestroy(handle_);
    handle_ = tjInitDecompress();
}

void MjpegDecoder::rescaleToLimited(std::uint8_t* data, std::size_t luma, std::size_t total) const {
    for (std::size_t i = 0; i < luma; ++i) data[i] = luma_lut_[data[i]];
    for (std::size_t i = luma; i < total; ++i) data[i] = chroma_lut_[data[i]];
}

namespace {

// 4:4:4 chroma row -> co-sited 4:2:2: sample k = [1 2 1]/4 around pixel 2k (edge repeated).
void filterChromaRow(const std::uint8_t* src, int width, std::uint8_t* dst) {
    const int cw = (width + 1) / 2;
    for (int k = 0; k < cw; ++k) {
        const int x = 2 * k;
        const int left = src[x > 0 ? x - 1 : x];
        const int right = src[x + 1 < width ? x + 1 : x];
        dst[k] = static_cast<std::uint8_t>((left + 2 * src[x] + right + 2) / 4);
    }
}

}  // namespace

MjpegStatus MjpegDecoder::decode(const std::uint8_t* data, std::size_t size,
                                 std::vector<std::uint8_t>& storage, FrameView& out) {
    if (handle_ == nullptr) return fail(MjpegStatus::Unsupported, tjGetErrorStr2(nullptr));
    if (!jpegLooksComplete(data, size)) {
        return fail(MjpegStatus::Corrupt, "truncated JPEG (" + std::to_string(size) +
                                              " bytes, no start/end-of-image marker)");
    }
    int width = 0;
    int height = 0;
    int subsamp = 0;
    int colorspace = 0;
    if (tjDecompressHeader3(handle_, data, static_cast<unsigned long>(size), &width, &height,
                            &subsamp, &colorspace) != 0) {
        const std::string why = tjGetErrorStr2(handle_);
        resetHandle();
        return fail(MjpegStatus::Corrupt, "corrupt JPEG header: " + why);
    }
    if (width <= 0 || height <= 0) return fail(MjpegStatus::Corrupt, "JPEG with no pixels");
    // Checked before the planes are allocated: a corrupt header may claim 65535x65535.
    if (width > kMaxFrameSide || height > kMaxFrameSide) {
        return fail(MjpegStatus::Corrupt, "JPEG header claims " + std::to_string(width) + "x" +
                                              std::to_string(height) + ", more than " +
                                              std::to_string(kMaxFrameSide) + " a side");
    }
    const bool gray = subsamp == TJSAMP_GRAY;
    if (!gray && colorspace != TJCS_YCbCr) {
        return fail(MjpegStatus::Unsupported, "JPEG colour space is not YCbCr");
    }
    PixelFormat format = PixelFormat::Yuv422p;
    if (subsamp == TJSAMP_420 || gray) {
        format = PixelFormat::Yuv420p;
    } else if (subsamp != TJSAMP_422 && subsamp != TJSAMP_444) {
        return fail(MjpegStatus::Unsupported, subsamp == TJSAMP_411
                                                  ? "JPEG subsampling 4:1:1 is not supported"
                                                  : "JPEG subsampling 4:4:0 is not supported");
    }
    const int cw = (width + 1) / 2;
    const int ch = format == PixelFormat::Yuv420p ? (height + 1) / 2 : height;
    const std::size_t luma = static_cast<std::size_t>(width) * height;
    const std::size_t chroma = static_cast<std::size_t>(cw) * ch;
    if (storage.size() < luma + 2 * chroma) storage.resize(luma + 2 * chroma);
    std::uint8_t* y = storage.data();
    std::uint8_t* u = y + luma;
    std::uint8_t* v = u + chroma;

    MjpegStatus status = MjpegStatus::Ok;
    if (subsamp == TJSAMP_444) {
        if (scratch_.size() < 2 * luma) scratch_.resize(2 * luma);
        std::uint8_t* planes[3] = {y, scratch_.data(), scratch_.data() + luma};
        int strides[3] = {width, width, width};
        status = decodePlanes(data, size, planes, strides, width, height);
        for (int r = 0; status == MjpegStatus::Ok && r < height; ++r) {
            const std::size_t row = static_cast<std::size_t>(r) * width;
            filterChromaRow(planes[1] + row, width, u + static_cast<std::size_t>(r) * cw);
            filterChromaRow(planes[2] + row, width, v + static_cast<std::size_t>(r) * cw);
        }
    } else {
        // tjPlaneWidth/Height equal (w+1)/2 and h or (h+1)/2 for 4:2:2 and 4:2:0.
        std::uint8_t* planes[3] = {y, u, v};
        int strides[3] = {width, cw, cw};
        status = decodePlanes(data, size, planes, strides, width, height);
        if (gray) std::memset(u, 128, 2 * chroma);
    }
    if (status != MjpegStatus::Ok) return status;
    if (options_.full_range) rescaleToLimited(storage.data(), luma, luma + 2 * chroma);

    out.format = format;
    out.width = width;
    out.height = height;
    out.plane[0] = y;
    out.plane[1] = u;
    out.plane[2] = v;
    out.stride[0] = width;
    out.stride[1] = cw;
    out.stride[2] = cw;
    return MjpegStatus::Ok;
}

}  // namespace facebox
