// Preview rendering (see preview.hpp). The frame is never converted to RGB at full size: the
// luma plane is area-averaged and the chroma scaled straight to the preview grid (hal/
// frame_jpeg's FrameScaler, shared with the reference video), then one BT.601 limited-range
// NV12 -> BGR conversion runs at preview size, the overlay is drawn on that, and TurboJPEG
// compresses it (4:2:0, fast DCT; hal/frame_jpeg's JpegEncoder).
//
// Cost, 1280x720 YUYV -> 640x360, x86-64 Release, one core of a busy 2-core VM: ~1.0-1.1 ms a
// frame (median of 100; test_preview.cpp prints it): JPEG ~0.45 ms, YUYV split + scaling
// ~0.17, NV12 -> BGR ~0.11, overlay and text the rest.
#include "firmware-app/net/preview.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <span>
#include <utility>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "hal/frame_jpeg.hpp"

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

}  // namespace

struct PreviewRenderer::Impl {
    std::vector<MarkerDef> markers;
    int out_width = 640;
    FrameScaler scaler;
    std::unique_ptr<JpegEncoder> jpeg;
    cv::Mat bgr, card;  // the preview-size image and the NO CAMERA card, reused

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

// Y and chroma planes scaled to the preview grid (even-sized: NV12 needs it; the odd
// column/row is cropped afterwards), then converted once.
cv::Mat PreviewRenderer::Impl::toBgr(const FrameView& f) {
    const int out_h = scaledHeight(f.width, f.height, out_width, false);
    const Nv12View small = scaler.scale(f, out_width + (out_width & 1), out_h + (out_h & 1));
    const cv::Mat y(small.height, small.width, CV_8UC1, const_cast<std::uint8_t*>(small.y),
                    static_cast<std::size_t>(small.y_stride));
    const cv::Mat uv(small.height / 2, small.width / 2, CV_8UC2,
                     const_cast<std::uint8_t*>(small.uv),
                     static_cast<std::size_t>(small.uv_stride));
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
            cv::line(img, fixedPoint(cx - half, ly), fixedPoint(cx + half, ly), colour, thickness(),
                     cv::LINE_AA, kShift);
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

void PreviewRenderer::Impl::encode(const cv::Mat& img, std::vector<std::uint8_t>& out) {
    // Empty on failure: the caller serves nothing this time rather than a broken image.
    const std::span<const std::uint8_t> bytes =
        jpeg->encodeBgr(img.data, static_cast<int>(img.step), img.cols, img.rows);
    out.assign(bytes.begin(), bytes.end());
}

PreviewRenderer::PreviewRenderer(const Layout& layout, int out_width, int jpeg_quality)
    : impl_(std::make_unique<Impl>()) {
    impl_->markers = layout.markers;
    impl_->out_width = std::max(2, out_width);
    impl_->jpeg = std::make_unique<JpegEncoder>(jpeg_quality);
}

PreviewRenderer::~PreviewRenderer() = default;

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
    if (!usableFrame(frame)) {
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
