// Preview rendering (see preview.hpp). The frame is never converted to RGB at full size: the
// luma plane is area-averaged and the chroma scaled straight to the preview grid (cv::resize),
// then one BT.601 limited-range NV12 -> BGR conversion runs at preview size, the overlay is
// drawn on that, and TurboJPEG compresses it (4:2:0, fast DCT).
//
// Cost, 1280x720 YUYV -> 640x360, x86-64 Release, one core of a busy 2-core VM: ~1.0-1.1 ms a
// frame (median of 100; test_preview.cpp prints it): JPEG ~0.45 ms, YUYV split + scaling
// ~0.17, NV12 -> BGR ~0.11, overlay and text the rest.
#include "firmware-app/net/preview.hpp"

#include <turbojpeg.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <utility>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace facebox::net {
namespace {

// BGR colours of the overlay.
const cv::Scalar kBlueMark{255, 150, 30};
const cv::Scalar kGreenMark{60, 235, 60};
const cv::Scalar kLostRed{0, 0, 255};
const cv::Scalar kWhite{245, 245, 245};
const cv::Scalar kGrey{170, 170, 170};
const cv::Scalar kCardBg{30, 28, 26};

constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;
// Chroma is scaled bilinearly: at 2x it averages the same 2 samples INTER_AREA would, at 4x
// (4:2:2 rows -> 4:2:0 preview) the middle 2 of 4, which no one sees in chroma; OpenCV's area
// filter has no SIMD path for 2-channel or non-2x factors and took 0.35 ms of the 1.3.
constexpr int kChromaInterp = cv::INTER_LINEAR;
constexpr int kShift = 4;  // fractional bits of drawing coordinates (sub-pixel markers)
constexpr double kOne = 1 << kShift;

cv::Point fixedPoint(double x, double y) {
    return {static_cast<int>(std::lround(x * kOne)), static_cast<int>(std::lround(y * kOne))};
}

cv::Scalar stateColour(const std::string& state) {
    if (state == "tracking") return {90, 220, 90};
    if (state == "searching") return {40, 190, 255};
    if (state == "calibrating") return {255, 210, 80};
    if (state == "no camera") return {80, 80, 255};
    return kWhite;
}

std::string upper(std::string s) {
    for (char& c : s) {
        if (c >= 'a' && c <= 'z') c = static_cast<char>(c - 'a' + 'A');
    }
    return s;
}

// Darkens a strip so text over the picture stays readable.
void shade(cv::Mat& img, cv::Rect strip, double keep) {
    strip &= cv::Rect(0, 0, img.cols, img.rows);
    if (strip.empty()) return;
    cv::Mat roi = img(strip);
    roi.convertTo(roi, -1, keep, 0.0);
}

// Greedy word wrap to max_width pixels; a word longer than a line gets a line of its own.
std::vector<std::string> wrap(const std::string& text, double scale, int thickness, int max_width) {
    std::vector<std::string> lines;
    std::string line;
    std::size_t pos = 0;
    while (pos < text.size()) {
        std::size_t end = text.find(' ', pos);
        if (end == std::string::npos) end = text.size();
        const std::string word = text.substr(pos, end - pos);
        pos = end + 1;
        if (word.empty()) continue;
        const std::string candidate = line.empty() ? word : line + " " + word;
        int base = 0;
        if (!line.empty() &&
            cv::getTextSize(candidate, kFont, scale, thickness, &base).width > max_width) {
            lines.push_back(line);
            line = word;
        } else {
            line = candidate;
        }
    }
    if (!line.empty()) lines.push_back(line);
    return lines;
}

// Planes present for the format (packed YUYV has whole pixel pairs).
bool usable(const FrameView& f) {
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

}  // namespace

struct PreviewRenderer::Impl {
    std::vector<MarkerDef> markers;
    int out_width = 640;
    int quality = 80;
    tjhandle tj = nullptr;
    unsigned char* jbuf = nullptr;  // TurboJPEG output buffer, sized for the worst case
    unsigned long jbuf_capacity = 0;
    // Preview-size planes and image, reused; yuyv_* hold a deinterleaved YUYV frame.
    cv::Mat y, uv, u_small, v_small, bgr, card;
    std::vector<cv::Mat> yuyv_planes{2};

    // Text metrics for this width: everything is laid out for 640 px and scaled.
    [[nodiscard]] double k() const { return std::max(0.4, out_width / 640.0); }
    [[nodiscard]] int thickness() const { return std::max(1, static_cast<int>(std::lround(k()))); }

    cv::Mat toBgr(const FrameView& frame);
    void drawMarkers(cv::Mat& img, const FrameResult& result, double sx, double sy) const;
    void drawEyes(cv::Mat& img, const FrameResult& result, double sx, double sy) const;
    void drawStatus(cv::Mat& img, const PreviewOverlay& overlay, const FrameResult* result) const;
    void drawCalibration(cv::Mat& img, const std::string& text) const;
    void drawRec(cv::Mat& img) const;
    void encode(const cv::Mat& img, std::vector<std::uint8_t>& jpeg);
};

// Y and chroma planes area-averaged to the preview grid (even-sized: NV12 needs it; the odd
// column/row is cropped afterwards), then converted once.
cv::Mat PreviewRenderer::Impl::toBgr(const FrameView& f) {
    const int out_h = std::max(
        1, static_cast<int>(std::lround(static_cast<double>(f.height) * out_width / f.width)));
    const int ew = out_width + (out_width & 1);
    const int eh = out_h + (out_h & 1);
    y.create(eh, ew, CV_8UC1);
    uv.create(eh / 2, ew / 2, CV_8UC2);
    const cv::Size yz = y.size();
    const cv::Size cz = uv.size();
    const int cw = (f.width + 1) / 2;
    auto* p0 = const_cast<std::uint8_t*>(f.plane[0]);  // cv::Mat headers are read here only
    auto* p1 = const_cast<std::uint8_t*>(f.plane[1]);
    auto* p2 = const_cast<std::uint8_t*>(f.plane[2]);
    switch (f.format) {
        case PixelFormat::Yuyv: {
            const cv::Mat packed(f.height, f.width, CV_8UC2, p0,
                                 static_cast<std::size_t>(f.stride[0]));
            cv::split(packed, yuyv_planes);  // Y, and U V U V ... (one full-frame pass)
            cv::resize(yuyv_planes[0], y, yz, 0, 0, cv::INTER_AREA);
            cv::resize(yuyv_planes[1].reshape(2), uv, cz, 0, 0, kChromaInterp);
            break;
        }
        case PixelFormat::Yuv422p:
        case PixelFormat::Yuv420p: {
            const int ch = f.format == PixelFormat::Yuv422p ? f.height : (f.height + 1) / 2;
            const cv::Mat py(f.height, f.width, CV_8UC1, p0, static_cast<std::size_t>(f.stride[0]));
            const cv::Mat pu(ch, cw, CV_8UC1, p1, static_cast<std::size_t>(f.stride[1]));
            const cv::Mat pv(ch, cw, CV_8UC1, p2, static_cast<std::size_t>(f.stride[2]));
            cv::resize(py, y, yz, 0, 0, cv::INTER_AREA);
            cv::resize(pu, u_small, cz, 0, 0, kChromaInterp);
            cv::resize(pv, v_small, cz, 0, 0, kChromaInterp);
            const cv::Mat parts[2] = {u_small, v_small};
            cv::merge(parts, 2, uv);
            break;
        }
        case PixelFormat::Nv12: {
            const cv::Mat py(f.height, f.width, CV_8UC1, p0, static_cast<std::size_t>(f.stride[0]));
            const cv::Mat puv((f.height + 1) / 2, cw, CV_8UC2, p1,
                              static_cast<std::size_t>(f.stride[1]));
            cv::resize(py, y, yz, 0, 0, cv::INTER_AREA);
            cv::resize(puv, uv, cz, 0, 0, kChromaInterp);
            break;
        }
    }
    // OpenCV's YUV 4:2:0 conversions are BT.601 limited range, like every facebox source.
    cv::cvtColorTwoPlane(y, uv, bgr, cv::COLOR_YUV2BGR_NV12);
    return bgr(cv::Rect(0, 0, out_width, out_h));
}

void PreviewRenderer::Impl::drawMarkers(cv::Mat& img, const FrameResult& result, double sx,
                                        double sy) const {
    const std::size_t n = std::min(markers.size(), result.markers.size());
    const double r = 4.5 * k();
    for (std::size_t i = 0; i < n; ++i) {
        const MarkerDef& def = markers[i];
        const MarkerObservation& obs = result.markers[i];
        // Pixel centres map as (x + 0.5) * s - 0.5 (facebox's pixel-centre convention).
        const double cx = (obs.pos.x + 0.5) * sx - 0.5;
        const double cy = (obs.pos.y + 0.5) * sy - 0.5;
        const double hw = def.window_w * sx / 2.0;
        const double hh = def.window_h * sy / 2.0;
        const cv::Scalar colour =
            obs.lost ? kLostRed : (def.color == MarkerColor::Blue ? kBlueMark : kGreenMark);
        cv::rectangle(img, fixedPoint(cx - hw, cy - hh), fixedPoint(cx + hw, cy + hh), colour,
                      obs.lost ? 2 : 1, cv::LINE_AA, kShift);
        if (obs.lost) {
            const int t = std::max(2, thickness() + 1);
            cv::line(img, fixedPoint(cx - r, cy - r), fixedPoint(cx + r, cy + r), colour, t,
                     cv::LINE_AA, kShift);
            cv::line(img, fixedPoint(cx - r, cy + r), fixedPoint(cx + r, cy - r), colour, t,
                     cv::LINE_AA, kShift);
        } else {
            cv::circle(img, fixedPoint(cx, cy), static_cast<int>(std::lround(r * kOne)), colour,
                       thickness(), cv::LINE_AA, kShift);
        }
    }
}

// Each eye (pipeline/eyes.hpp): the iris as measured (a circle, yellow; grey while the pupil is
// held: closed or not seen) with a cross at the pupil, and the two lids as short lines across
// the pupil's column.
void PreviewRenderer::Impl::drawEyes(cv::Mat& img, const FrameResult& result, double sx,
                                     double sy) const {
    const cv::Scalar kEye{40, 220, 250};
    for (const EyeObservation& e : result.eyes) {
        const double cx = (e.pupil.x + 0.5) * sx - 0.5;
        const double cy = (e.pupil.y + 0.5) * sy - 0.5;
        const cv::Scalar colour = e.found ? kEye : kGrey;
        const double arm = 3.0 * k();
        cv::line(img, fixedPoint(cx - arm, cy), fixedPoint(cx + arm, cy), colour, thickness(),
                 cv::LINE_AA, kShift);
        cv::line(img, fixedPoint(cx, cy - arm), fixedPoint(cx, cy + arm), colour, thickness(),
                 cv::LINE_AA, kShift);
        if (e.found && e.iris_radius > 0.0F) {
            cv::circle(img, fixedPoint(cx, cy),
                       static_cast<int>(std::lround(e.iris_radius * sx * kOne)), colour,
                       thickness(), cv::LINE_AA, kShift);
        }
        const double half = std::max(6.0 * k(), 1.2 * e.iris_radius * sx);
        for (const float lid : {e.upper_lid, e.lower_lid}) {
            const double ly = (lid + 0.5) * sy - 0.5;
            cv::line(img, fixedPoint(cx - half, ly), fixedPoint(cx + half, ly), colour,
                     thickness(), cv::LINE_AA, kShift);
        }
    }
}

// Top strip: state (in its colour), fps, lost markers; REC dot on the right.
void PreviewRenderer::Impl::drawStatus(cv::Mat& img, const PreviewOverlay& overlay,
                                       const FrameResult* result) const {
    const double scale = 0.5 * k();
    const int t = thickness();
    const int bar = static_cast<int>(std::lround(24 * k()));
    const int pad = static_cast<int>(std::lround(8 * k()));
    const int baseline = static_cast<int>(std::lround(17 * k()));
    shade(img, {0, 0, img.cols, bar}, 0.4);
    int base = 0;
    int x = pad;
    const std::string state = upper(overlay.state.empty() ? "idle" : overlay.state);
    cv::putText(img, state, {x, baseline}, kFont, scale, stateColour(overlay.state), t + 1,
                cv::LINE_AA);
    x += cv::getTextSize(state, kFont, scale, t + 1, &base).width + 2 * pad;
    char text[64];
    std::snprintf(text, sizeof text, "%.1f fps", overlay.fps);
    cv::putText(img, text, {x, baseline}, kFont, scale, kWhite, t, cv::LINE_AA);
    x += cv::getTextSize(text, kFont, scale, t, &base).width + 2 * pad;
    if (result != nullptr && !result->markers.empty()) {
        int lost = 0;
        for (const MarkerObservation& m : result->markers) lost += m.lost ? 1 : 0;
        if (lost > 0) {
            std::snprintf(text, sizeof text, "%d/%zu lost", lost, result->markers.size());
        } else {
            std::snprintf(text, sizeof text, "%zu markers", result->markers.size());
        }
        cv::putText(img, text, {x, baseline}, kFont, scale, lost > 0 ? kLostRed : kGrey, t,
                    cv::LINE_AA);
    }
    if (overlay.recording) drawRec(img);
}

// A red dot and "REC" in the top right corner.
void PreviewRenderer::Impl::drawRec(cv::Mat& img) const {
    const double scale = 0.5 * k();
    const int t = thickness() + 1;
    const int pad = static_cast<int>(std::lround(8 * k()));
    int base = 0;
    const int tx = img.cols - pad - cv::getTextSize("REC", kFont, scale, t, &base).width;
    const double rr = 5.0 * k();
    cv::circle(img, fixedPoint(tx - pad - rr, 12.0 * k()), static_cast<int>(std::lround(rr * kOne)),
               kLostRed, cv::FILLED, cv::LINE_AA, kShift);
    cv::putText(img, "REC", {tx, static_cast<int>(std::lround(17 * k()))}, kFont, scale, kWhite, t,
                cv::LINE_AA);
}

// Bottom strip: the calibration step, wrapped to the width.
void PreviewRenderer::Impl::drawCalibration(cv::Mat& img, const std::string& text) const {
    if (text.empty()) return;
    const double scale = 0.55 * k();
    const int t = thickness();
    const int pad = static_cast<int>(std::lround(8 * k()));
    const std::vector<std::string> lines = wrap(text, scale, t, img.cols - 2 * pad);
    const int line_h = static_cast<int>(std::lround(22 * k()));
    const int top = img.rows - static_cast<int>(lines.size()) * line_h - pad;
    shade(img, {0, top, img.cols, img.rows - top}, 0.35);
    for (std::size_t i = 0; i < lines.size(); ++i) {
        const int y = top + static_cast<int>(i + 1) * line_h - static_cast<int>(6 * k());
        cv::putText(img, lines[i], {pad, y}, kFont, scale, stateColour("calibrating"), t,
                    cv::LINE_AA);
    }
}

void PreviewRenderer::Impl::encode(const cv::Mat& img, std::vector<std::uint8_t>& jpeg) {
    const unsigned long need = tjBufSize(img.cols, img.rows, TJSAMP_420);
    if (need > jbuf_capacity) {
        tjFree(jbuf);
        jbuf = tjAlloc(static_cast<int>(need));
        jbuf_capacity = jbuf != nullptr ? need : 0;
    }
    unsigned long size = jbuf_capacity;
    if (jbuf == nullptr ||
        tjCompress2(tj, img.data, img.cols, static_cast<int>(img.step), img.rows, TJPF_BGR, &jbuf,
                    &size, TJSAMP_420, quality, TJFLAG_NOREALLOC | TJFLAG_FASTDCT) != 0) {
        jpeg.clear();  // the caller serves nothing this time rather than a broken image
        return;
    }
    jpeg.assign(jbuf, jbuf + size);
}

PreviewRenderer::PreviewRenderer(const Layout& layout, int out_width, int jpeg_quality)
    : impl_(std::make_unique<Impl>()) {
    impl_->markers = layout.markers;
    impl_->out_width = std::max(2, out_width);
    impl_->quality = std::clamp(jpeg_quality, 1, 100);
    impl_->tj = tjInitCompress();
    if (impl_->tj == nullptr) {
        throw std::runtime_error(std::string("libjpeg-turbo: ") + tjGetErrorStr2(nullptr));
    }
}

PreviewRenderer::~PreviewRenderer() {
    if (impl_ == nullptr) return;
    if (impl_->tj != nullptr) tjDestroy(impl_->tj);
    tjFree(impl_->jbuf);
}

PreviewRenderer::PreviewRenderer(PreviewRenderer&&) noexcept = default;
PreviewRenderer& PreviewRenderer::operator=(PreviewRenderer&& other) noexcept {
    std::swap(impl_, other.impl_);
    return *this;
}

int PreviewRenderer::outWidth() const {
    return impl_->out_width;
}

void PreviewRenderer::render(const FrameView& frame, const FrameResult& result,
                             const PreviewOverlay& overlay, std::vector<std::uint8_t>& jpeg) {
    if (!usable(frame)) {
        renderNoCamera(overlay, jpeg);
        return;
    }
    cv::Mat img = impl_->toBgr(frame);
    const double sx = static_cast<double>(impl_->bgr.cols) / frame.width;
    const double sy = static_cast<double>(impl_->bgr.rows) / frame.height;
    impl_->drawMarkers(img, result, sx, sy);
    impl_->drawEyes(img, result, sx, sy);
    impl_->drawStatus(img, overlay, &result);
    impl_->drawCalibration(img, overlay.calibration);
    impl_->encode(img, jpeg);
}

void PreviewRenderer::renderNoCamera(const PreviewOverlay& overlay,
                                     std::vector<std::uint8_t>& jpeg) {
    Impl& m = *impl_;
    const int w = m.out_width;
    const int h = std::max(2, w * 9 / 16);
    m.card.create(h, w, CV_8UC3);
    m.card.setTo(kCardBg);
    const double k = m.k();
    int base = 0;
    // "NO CAMERA" across about 60% of the width, centred a little above the middle.
    const int t = std::max(2, static_cast<int>(std::lround(3 * k)));
    const double unit = cv::getTextSize("NO CAMERA", kFont, 1.0, t, &base).width;
    const double scale = 0.6 * w / unit;
    const cv::Size big = cv::getTextSize("NO CAMERA", kFont, scale, t, &base);
    const int by = h / 2 + big.height / 2 - static_cast<int>(12 * k);
    cv::putText(m.card, "NO CAMERA", {(w - big.width) / 2, by}, kFont, scale, {210, 210, 210}, t,
                cv::LINE_AA);
    const std::string sub = overlay.state.empty() || overlay.state == "no camera"
                                ? "waiting for the camera"
                                : overlay.state;
    const double sub_scale = 0.6 * k;
    const cv::Size small = cv::getTextSize(sub, kFont, sub_scale, m.thickness(), &base);
    cv::putText(m.card, sub, {(w - small.width) / 2, by + static_cast<int>(36 * k)}, kFont,
                sub_scale, stateColour("no camera"), m.thickness(), cv::LINE_AA);
    if (overlay.recording) m.drawRec(m.card);
    m.drawCalibration(m.card, overlay.calibration);
    m.encode(m.card, jpeg);
}

}  // namespace facebox::net
