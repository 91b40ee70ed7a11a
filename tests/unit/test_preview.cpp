// Tests of the HTTP preview image (firmware-app/net/preview.cpp): size and aspect, the lost
// marker drawn red and a tracked one not, the same picture from every pixel format, odd
// output widths, the NO CAMERA card, and the time per render (printed, not asserted).
// FACEBOX_PREVIEW_OUT=DIR writes the rendered preview and card there to look at.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "firmware-app/config/default_config.hpp"
#include "firmware-app/net/preview.hpp"
#include "hal/synth/session.hpp"

namespace facebox {
namespace {

using net::PreviewOverlay;
using net::PreviewRenderer;

constexpr int kW = 1280;
constexpr int kH = 720;

// One synthetic frame in all four layouts, with the true marker positions as the result.
struct Scene {
    Layout layout;
    std::vector<std::uint8_t> yuyv, p422, p420, nv12;
    FrameResult result;
    std::size_t lost_marker = 0;
    std::size_t tracked_marker = 0;

    Scene() : layout(defaultConfig().layout) {
        SynthOptions options;
        SynthSession session(layout, options);
        yuyv.resize(static_cast<std::size_t>(kW) * kH * 2);
        session.render(0, yuyv);
        std::vector<float> weights(layout.blendshapes.size());
        std::vector<Vec2> truth(layout.markers.size());
        session.truth(0, weights, truth);
        result.markers.resize(truth.size());
        for (std::size_t i = 0; i < truth.size(); ++i) {
            result.markers[i] = {truth[i], 20.0F, false};
        }
        // Lose a marker away from the edges; check a tracked one far from it.
        lost_marker = layout.markers.size() / 2;
        result.markers[lost_marker].lost = true;
        result.lost = 1;
        float best = 0.0F;
        for (std::size_t i = 0; i < truth.size(); ++i) {
            const Vec2 d = truth[i] - truth[lost_marker];
            const float dist = std::min(std::hypot(d.x, d.y), 150.0F);
            if (i != lost_marker && dist > best && truth[i].y > 80 && truth[i].y < kH - 120) {
                best = dist;
                tracked_marker = i;
            }
        }
        toPlanar();
    }

    void toPlanar() {
        const std::size_t luma = static_cast<std::size_t>(kW) * kH;
        const int cw = kW / 2;
        p422.resize(luma * 2);
        p420.resize(luma * 3 / 2);
        nv12.resize(luma * 3 / 2);
        std::uint8_t* u422 = p422.data() + luma;
        std::uint8_t* v422 = u422 + luma / 2;
        for (int y = 0; y < kH; ++y) {
            for (int x = 0; x < kW; ++x) {
                const std::uint8_t luma_byte = yuyv[(static_cast<std::size_t>(y) * kW + x) * 2];
                p422[static_cast<std::size_t>(y) * kW + x] = luma_byte;
                p420[static_cast<std::size_t>(y) * kW + x] = luma_byte;
                nv12[static_cast<std::size_t>(y) * kW + x] = luma_byte;
            }
            for (int c = 0; c < cw; ++c) {
                const std::uint8_t* pair = &yuyv[(static_cast<std::size_t>(y) * kW + 2 * c) * 2];
                u422[static_cast<std::size_t>(y) * cw + c] = pair[1];
                v422[static_cast<std::size_t>(y) * cw + c] = pair[3];
            }
        }
        std::uint8_t* u420 = p420.data() + luma;
        std::uint8_t* v420 = u420 + luma / 4;
        std::uint8_t* uv = nv12.data() + luma;
        for (int y = 0; y < kH / 2; ++y) {
            for (int c = 0; c < cw; ++c) {
                const std::size_t a = static_cast<std::size_t>(2 * y) * cw + c;
                const std::size_t b = a + cw;
                const auto u = static_cast<std::uint8_t>((u422[a] + u422[b] + 1) / 2);
                const auto v = static_cast<std::uint8_t>((v422[a] + v422[b] + 1) / 2);
                u420[static_cast<std::size_t>(y) * cw + c] = u;
                v420[static_cast<std::size_t>(y) * cw + c] = v;
                uv[(static_cast<std::size_t>(y) * cw + c) * 2] = u;
                uv[(static_cast<std::size_t>(y) * cw + c) * 2 + 1] = v;
            }
        }
    }

    [[nodiscard]] FrameView view(PixelFormat format) const {
        const std::size_t luma = static_cast<std::size_t>(kW) * kH;
        FrameView f;
        f.format = format;
        f.width = kW;
        f.height = kH;
        switch (format) {
            case PixelFormat::Yuyv:
                f.plane[0] = yuyv.data();
                f.stride[0] = kW * 2;
                break;
            case PixelFormat::Yuv422p:
                f.plane[0] = p422.data();
                f.plane[1] = p422.data() + luma;
                f.plane[2] = p422.data() + luma + luma / 2;
                f.stride[0] = kW;
                f.stride[1] = f.stride[2] = kW / 2;
                break;
            case PixelFormat::Yuv420p:
                f.plane[0] = p420.data();
                f.plane[1] = p420.data() + luma;
                f.plane[2] = p420.data() + luma + luma / 4;
                f.stride[0] = kW;
                f.stride[1] = f.stride[2] = kW / 2;
                break;
            case PixelFormat::Nv12:
                f.plane[0] = nv12.data();
                f.plane[1] = nv12.data() + luma;
                f.stride[0] = f.stride[1] = kW;
                break;
        }
        return f;
    }
};

const Scene& scene() {
    static const Scene s;
    return s;
}

PreviewOverlay calibratingOverlay() {
    PreviewOverlay o;
    o.state = "calibrating";
    o.calibration = "step 3/15: jaw_open - make the pose, press POSE";
    o.fps = 29.97;
    o.recording = true;
    return o;
}

cv::Mat decode(const std::vector<std::uint8_t>& jpeg) {
    return cv::imdecode(
        cv::Mat(1, static_cast<int>(jpeg.size()), CV_8UC1, const_cast<std::uint8_t*>(jpeg.data())),
        cv::IMREAD_COLOR);
}

// Pixels near a preview point that are clearly red (not skin: skin has G well above B/2).
int redPixels(const cv::Mat& img, Vec2 p, int radius) {
    int n = 0;
    for (int y = static_cast<int>(p.y) - radius; y <= static_cast<int>(p.y) + radius; ++y) {
        for (int x = static_cast<int>(p.x) - radius; x <= static_cast<int>(p.x) + radius; ++x) {
            if (x < 0 || y < 0 || x >= img.cols || y >= img.rows) continue;
            const cv::Vec3b c = img.at<cv::Vec3b>(y, x);  // BGR
            if (c[2] > 150 && c[2] > c[1] + 90 && c[2] > c[0] + 90) ++n;
        }
    }
    return n;
}

// With FACEBOX_PREVIEW_OUT=DIR, writes NAME.jpg and NAME.png (decoded) there to look at.
void keep(const std::string& name, const std::vector<std::uint8_t>& jpeg, const cv::Mat& img) {
    const char* dir = std::getenv("FACEBOX_PREVIEW_OUT");
    if (dir == nullptr) return;
    std::ofstream(std::string(dir) + "/" + name + ".jpg", std::ios::binary)
        .write(reinterpret_cast<const char*>(jpeg.data()),
               static_cast<std::streamsize>(jpeg.size()));
    cv::imwrite(std::string(dir) + "/" + name + ".png", img);
}

Vec2 toPreview(Vec2 p, double s) {
    return {static_cast<float>((p.x + 0.5) * s - 0.5), static_cast<float>((p.y + 0.5) * s - 0.5)};
}

TEST(Preview, SizeLostMarkerRedTrackedNot) {
    const Scene& s = scene();
    PreviewRenderer renderer(s.layout, 640);
    std::vector<std::uint8_t> jpeg;
    renderer.render(s.view(PixelFormat::Yuyv), s.result, calibratingOverlay(), jpeg);
    ASSERT_FALSE(jpeg.empty());
    const cv::Mat img = decode(jpeg);
    ASSERT_FALSE(img.empty());
    keep("preview", jpeg, img);
    EXPECT_EQ(img.cols, 640);
    EXPECT_EQ(img.rows, 360);

    const double scale = 640.0 / kW;
    const Vec2 lost = toPreview(s.result.markers[s.lost_marker].pos, scale);
    const Vec2 tracked = toPreview(s.result.markers[s.tracked_marker].pos, scale);
    EXPECT_GE(redPixels(img, lost, 3), 6) << "lost marker at " << lost.x << "," << lost.y;
    EXPECT_EQ(redPixels(img, tracked, 4), 0)
        << "tracked marker at " << tracked.x << "," << tracked.y;

    // Not blank: a face with some contrast, neither black nor white.
    cv::Scalar mean;
    cv::Scalar sd;
    cv::meanStdDev(img, mean, sd);
    EXPECT_GT(mean[2], 60.0);
    EXPECT_LT(mean[2], 230.0);
    EXPECT_GT(sd[1], 10.0);
}

// The eye overlay: the measured iris and both lids in yellow where the pupil was found; a
// held pupil (a closed eye) is only a grey cross.
int yellowPixels(const cv::Mat& img, Vec2 p, int radius) {
    int n = 0;
    for (int y = static_cast<int>(p.y) - radius; y <= static_cast<int>(p.y) + radius; ++y) {
        for (int x = static_cast<int>(p.x) - radius; x <= static_cast<int>(p.x) + radius; ++x) {
            if (x < 0 || y < 0 || x >= img.cols || y >= img.rows) continue;
            const cv::Vec3b c = img.at<cv::Vec3b>(y, x);  // BGR
            if (c[1] > 180 && c[2] > 200 && c[0] + 80 < c[1]) ++n;
        }
    }
    return n;
}

TEST(Preview, EyesShowTheirPupilAndLids) {
    const Scene& s = scene();
    ASSERT_EQ(s.layout.eyes.size(), 2U);
    FrameResult r = s.result;
    r.eyes.assign(2, EyeObservation{});
    for (EyeObservation& e : r.eyes) {
        e.found = true;
        e.confidence = 1.0F;
        e.iris_radius = 11.5F;
        e.upper_lid = 280.0F;
        e.lower_lid = 307.0F;
    }
    r.eyes[0].pupil = {750.0F, 295.0F};
    r.eyes[1].pupil = {530.0F, 295.0F};
    PreviewRenderer renderer(s.layout, 640);
    std::vector<std::uint8_t> jpeg;
    renderer.render(s.view(PixelFormat::Yuyv), r, calibratingOverlay(), jpeg);
    const cv::Mat open = decode(jpeg);
    keep("preview_eyes", jpeg, open);
    r.eyes[0].found = false;  // closed: the held pupil
    renderer.render(s.view(PixelFormat::Yuyv), r, calibratingOverlay(), jpeg);
    const cv::Mat closed = decode(jpeg);
    const double scale = 640.0 / kW;
    const Vec2 left = toPreview(r.eyes[0].pupil, scale);
    const Vec2 right = toPreview(r.eyes[1].pupil, scale);
    const Vec2 upper = toPreview({750.0F, 280.0F}, scale);
    EXPECT_GE(yellowPixels(open, left, 8), 15) << "the iris circle and cross";
    EXPECT_GE(yellowPixels(open, upper, 2), 3) << "the upper lid's line";
    EXPECT_LE(yellowPixels(closed, left, 8), 2) << "a held pupil is not drawn as found";
    EXPECT_GE(yellowPixels(closed, right, 8), 15) << "the other eye still is";
}

TEST(Preview, EveryPixelFormatGivesTheSamePicture) {
    const Scene& s = scene();
    PreviewRenderer renderer(s.layout, 640);
    PreviewOverlay overlay;
    overlay.state = "tracking";
    overlay.fps = 30.0;
    std::vector<std::uint8_t> jpeg;
    renderer.render(s.view(PixelFormat::Yuyv), s.result, overlay, jpeg);
    const cv::Mat reference = decode(jpeg);
    ASSERT_FALSE(reference.empty());
    for (const PixelFormat f : {PixelFormat::Yuv422p, PixelFormat::Yuv420p, PixelFormat::Nv12}) {
        renderer.render(s.view(f), s.result, overlay, jpeg);
        const cv::Mat img = decode(jpeg);
        ASSERT_EQ(img.size(), reference.size()) << static_cast<int>(f);
        cv::Mat diff;
        cv::absdiff(img, reference, diff);
        const cv::Scalar mean = cv::mean(diff);
        for (int c = 0; c < 3; ++c) {
            EXPECT_LT(mean[c], 2.0) << "format " << static_cast<int>(f) << " channel " << c;
        }
        // Chroma subsampling and rounding differ; gross errors (a swapped U/V, a wrong stride)
        // would move most pixels by tens of levels.
        cv::Mat big;
        cv::compare(diff.reshape(1), 24, big, cv::CMP_GT);
        EXPECT_LT(cv::countNonZero(big), static_cast<int>(diff.total()) / 100)
            << "format " << static_cast<int>(f);
    }
}

TEST(Preview, OddOutputWidth) {
    const Scene& s = scene();
    PreviewRenderer renderer(s.layout, 321);
    std::vector<std::uint8_t> jpeg;
    renderer.render(s.view(PixelFormat::Nv12), s.result, calibratingOverlay(), jpeg);
    const cv::Mat img = decode(jpeg);
    ASSERT_FALSE(img.empty());
    EXPECT_EQ(img.cols, 321);
    EXPECT_EQ(img.rows, 181);  // round(720 * 321 / 1280)
    // The picture reaches the last column (the even-sized scratch image is cropped, not padded):
    // it continues the column before it.
    const cv::Scalar last = cv::mean(img.col(img.cols - 1).rowRange(40, 140));
    const cv::Scalar before = cv::mean(img.col(img.cols - 3).rowRange(40, 140));
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(last[c], before[c], 6.0) << "channel " << c;
    EXPECT_GT(last[0] + last[1] + last[2], 30.0);
}

TEST(Preview, NoCameraCard) {
    const Scene& s = scene();
    PreviewRenderer renderer(s.layout, 640);
    PreviewOverlay overlay;
    overlay.state = "no camera";
    std::vector<std::uint8_t> jpeg;
    renderer.renderNoCamera(overlay, jpeg);
    const cv::Mat img = decode(jpeg);
    ASSERT_FALSE(img.empty());
    keep("nocamera", jpeg, img);
    EXPECT_EQ(img.cols, 640);
    EXPECT_EQ(img.rows, 360);
    cv::Mat gray;
    cv::transform(img, gray, cv::Matx13f(0.114F, 0.587F, 0.299F));  // BGR -> luma
    EXPECT_LT(cv::mean(gray)[0], 60.0);
    // Text on it: some bright pixels, but mostly dark.
    cv::Mat bright;
    cv::compare(gray, 150, bright, cv::CMP_GT);
    EXPECT_GT(cv::countNonZero(bright), 500);
    EXPECT_LT(cv::countNonZero(bright), static_cast<int>(gray.total()) / 5);

    // An empty frame gives the card too.
    std::vector<std::uint8_t> again;
    renderer.render(FrameView{}, s.result, overlay, again);
    EXPECT_EQ(again, jpeg);
}

TEST(Preview, TimePerRender) {
    const Scene& s = scene();
    PreviewRenderer renderer(s.layout, 640);
    const PreviewOverlay overlay = calibratingOverlay();
    std::vector<std::uint8_t> jpeg;
    for (const PixelFormat f : {PixelFormat::Yuyv, PixelFormat::Nv12}) {
        const FrameView view = s.view(f);
        std::vector<double> ms;
        for (int i = 0; i < 100; ++i) {
            const auto t0 = std::chrono::steady_clock::now();
            renderer.render(view, s.result, overlay, jpeg);
            ms.push_back(
                std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0)
                    .count());
        }
        std::nth_element(ms.begin(), ms.begin() + 50, ms.end());
        std::printf("[preview] 1280x720 %s -> 640x360 JPEG (%zu bytes): median %.2f ms\n",
                    f == PixelFormat::Yuyv ? "YUYV" : "NV12", jpeg.size(), ms[50]);
        EXPECT_FALSE(jpeg.empty());
    }
}

}  // namespace
}  // namespace facebox
