// Frame scaling and JPEG encoding (see frame_jpeg.hpp).
#include "hal/frame_jpeg.hpp"

#include <turbojpeg.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace facebox {
namespace {

// Chroma is scaled bilinearly: at 2x it averages the same 2 samples INTER_AREA would, at 4x
// (4:2:2 rows -> 4:2:0) the middle 2 of 4, which no one sees in chroma; OpenCV's area filter
// has no SIMD path for 2-channel or non-2x factors and took 0.35 ms of the preview's 1.3.
constexpr int kChromaInterp = cv::INTER_LINEAR;

}  // namespace

bool usableFrame(const FrameView& f) {
    if (f.width <= 0 || f.height <= 0 || f.plane[0] == nullptr) return false;
    switch (f.format) {
        case PixelFormat::Yuyv:
            return f.width % 2 == 0;
        case PixelFormat::Nv12:
            return f.plane[1] != nullptr;
        case PixelFormat::Yuv422p:
        case PixelFormat::Yuv420p:
            return f.plane[1] != nullptr && f.plane[2] != nullptr;
    }
    return false;
}

int scaledHeight(int width, int height, int out_width, bool even) {
    const double h = static_cast<double>(height) * out_width / std::max(1, width);
    if (!even) return std::max(1, static_cast<int>(std::lround(h)));
    return std::max(2, 2 * static_cast<int>(std::lround(h / 2.0)));
}

struct FrameScaler::Impl {
    // Output planes, and the deinterleaved YUYV / small planar chroma, reused.
    cv::Mat y, uv, u_small, v_small;
    std::vector<cv::Mat> yuyv_planes{2};
};

FrameScaler::FrameScaler() : impl_(std::make_unique<Impl>()) {}
FrameScaler::~FrameScaler() = default;

Nv12View FrameScaler::scale(const FrameView& f, int out_width, int out_height) {
    Impl& m = *impl_;
    m.y.create(out_height, out_width, CV_8UC1);
    m.uv.create(out_height / 2, out_width / 2, CV_8UC2);
    const cv::Size yz = m.y.size();
    const cv::Size cz = m.uv.size();
    const int cw = (f.width + 1) / 2;
    auto* p0 = const_cast<std::uint8_t*>(f.plane[0]);  // cv::Mat headers are read here only
    auto* p1 = const_cast<std::uint8_t*>(f.plane[1]);
    auto* p2 = const_cast<std::uint8_t*>(f.plane[2]);
    switch (f.format) {
        case PixelFormat::Yuyv: {
            const cv::Mat packed(f.height, f.width, CV_8UC2, p0,
                                 static_cast<std::size_t>(f.stride[0]));
            cv::split(packed, m.yuyv_planes);  // Y, and U V U V ... (one full-frame pass)
            cv::resize(m.yuyv_planes[0], m.y, yz, 0, 0, cv::INTER_AREA);
            cv::resize(m.yuyv_planes[1].reshape(2), m.uv, cz, 0, 0, kChromaInterp);
            break;
        }
        case PixelFormat::Yuv422p:
        case PixelFormat::Yuv420p: {
            const int ch = f.format == PixelFormat::Yuv422p ? f.height : (f.height + 1) / 2;
            const cv::Mat py(f.height, f.width, CV_8UC1, p0, static_cast<std::size_t>(f.stride[0]));
            const cv::Mat pu(ch, cw, CV_8UC1, p1, static_cast<std::size_t>(f.stride[1]));
            const cv::Mat pv(ch, cw, CV_8UC1, p2, static_cast<std::size_t>(f.stride[2]));
            cv::resize(py, m.y, yz, 0, 0, cv::INTER_AREA);
            cv::resize(pu, m.u_small, cz, 0, 0, kChromaInterp);
            cv::resize(pv, m.v_small, cz, 0, 0, kChromaInterp);
            const cv::Mat parts[2] = {m.u_small, m.v_small};
            cv::merge(parts, 2, m.uv);
            break;
        }
        case PixelFormat::Nv12: {
            const cv::Mat py(f.height, f.width, CV_8UC1, p0, static_cast<std::size_t>(f.stride[0]));
            const cv::Mat puv((f.height + 1) / 2, cw, CV_8UC2, p1,
                              static_cast<std::size_t>(f.stride[1]));
            cv::resize(py, m.y, yz, 0, 0, cv::INTER_AREA);
            cv::resize(puv, m.uv, cz, 0, 0, kChromaInterp);
            break;
        }
    }
    return {m.y.data,  m.uv.data, static_cast<int>(m.y.step), static_cast<int>(m.uv.step),
            out_width, out_height};
}

struct JpegEncoder::Impl {
    int quality = 80;
    tjhandle tj = nullptr;
    unsigned char* jbuf = nullptr;  // TurboJPEG output buffer, sized for the worst case
    unsigned long jbuf_capacity = 0;
    cv::Mat y_full, u_full, v_full;  // encodeNv12's full-range planes
    std::vector<cv::Mat> uv_planes{2};

    bool reserve(int width, int height) {
        const unsigned long need = tjBufSize(width, height, TJSAMP_420);
        if (need > jbuf_capacity) {
            tjFree(jbuf);
            jbuf = tjAlloc(static_cast<int>(need));
            jbuf_capacity = jbuf != nullptr ? need : 0;
        }
        return jbuf != nullptr;
    }
};

JpegEncoder::JpegEncoder(int quality) : impl_(std::make_unique<Impl>()) {
    impl_->quality = std::clamp(quality, 1, 100);
    impl_->tj = tjInitCompress();
    if (impl_->tj == nullptr) {
        throw std::runtime_error(std::string("libjpeg-turbo: ") + tjGetErrorStr2(nullptr));
    }
}

JpegEncoder::~JpegEncoder() {
    if (impl_->tj != nullptr) tjDestroy(impl_->tj);
    tjFree(impl_->jbuf);
}

int JpegEncoder::quality() const {
    return impl_->quality;
}

std::span<const std::uint8_t> JpegEncoder::encodeBgr(const std::uint8_t* bgr, int stride, int width,
                                                     int height) {
    Impl& m = *impl_;
    if (!m.reserve(width, height)) return {};
    unsigned long size = m.jbuf_capacity;
    if (tjCompress2(m.tj, bgr, width, stride, height, TJPF_BGR, &m.jbuf, &size, TJSAMP_420,
                    m.quality, TJFLAG_NOREALLOC | TJFLAG_FASTDCT) != 0) {
        return {};
    }
    return {m.jbuf, static_cast<std::size_t>(size)};
}

std::span<const std::uint8_t> JpegEncoder::encodeNv12(const Nv12View& p, int width, int height) {
    Impl& m = *impl_;
    if (!m.reserve(width, height) || width > p.width || height > p.height) return {};
    const cv::Mat y(height, width, CV_8UC1, const_cast<std::uint8_t*>(p.y),
                    static_cast<std::size_t>(p.y_stride));
    const cv::Mat uv(height / 2, width / 2, CV_8UC2, const_cast<std::uint8_t*>(p.uv),
                     static_cast<std::size_t>(p.uv_stride));
    // BT.601 limited -> JFIF full range, in OpenCV's SIMD saturating convertTo.
    y.convertTo(m.y_full, CV_8U, 255.0 / 219.0, -16.0 * 255.0 / 219.0);
    cv::split(uv, m.uv_planes);
    const double cs = 255.0 / 224.0;
    m.uv_planes[0].convertTo(m.u_full, CV_8U, cs, 128.0 - 128.0 * cs);
    m.uv_planes[1].convertTo(m.v_full, CV_8U, cs, 128.0 - 128.0 * cs);
    const unsigned char* planes[3] = {m.y_full.data, m.u_full.data, m.v_full.data};
    const int strides[3] = {static_cast<int>(m.y_full.step), static_cast<int>(m.u_full.step),
                            static_cast<int>(m.v_full.step)};
    unsigned long size = m.jbuf_capacity;
    if (tjCompressFromYUVPlanes(m.tj, planes, width, strides, height, TJSAMP_420, &m.jbuf, &size,
                                m.quality, TJFLAG_NOREALLOC | TJFLAG_FASTDCT) != 0) {
        return {};
    }
    return {m.jbuf, static_cast<std::size_t>(size)};
}

}  // namespace facebox
