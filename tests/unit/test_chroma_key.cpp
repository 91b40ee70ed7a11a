// Chroma key: the linear-in-chroma weights equal the thesis' RGB distances; the scalar
// moments kernel agrees across pixel formats and finds dot centres.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "pipeline/chroma_key.hpp"
#include "test_frames.hpp"

namespace facebox {
namespace {

// The thesis' definition evaluated on the exact (unclamped) BT.601 inverse of (Y, U, V).
double thesisWeight(MarkerColor c, int y, int u, int v, double low, double high) {
    const double yy = (y - 16) * 255.0 / 219.0;
    const double cb = (u - 128) * 255.0 / 224.0;
    const double cr = (v - 128) * 255.0 / 224.0;
    const double r = (yy + 1.402 * cr) / 255.0;
    const double g = (yy - 0.344136 * cb - 0.714136 * cr) / 255.0;
    const double b = (yy + 1.772 * cb) / 255.0;
    const double d = c == MarkerColor::Blue ? 2 * b - r - g : 2 * g - r - b;
    return std::clamp((d - low) / (high - low), 0.0, 1.0);
}

TEST(ChromaKey, MatchesThesisDistancesForAnyLuma) {
    std::mt19937 rng(7);
    std::uniform_int_distribution<int> byte(16, 240);
    for (MarkerColor c : {MarkerColor::Blue, MarkerColor::Green}) {
        const ChromaKey k = makeChromaKey(c, 0.1F, 0.5F);
        for (int i = 0; i < 20000; ++i) {
            const int y = byte(rng), u = byte(rng), v = byte(rng);
            EXPECT_NEAR(keyWeight(k, static_cast<std::uint8_t>(u), static_cast<std::uint8_t>(v)),
                        thesisWeight(c, y, u, v, 0.1, 0.5), 2e-5)
                << "y=" << y << " u=" << u << " v=" << v;
        }
    }
}

TEST(ChromaKey, PaintIsKeyedSkinIsNot) {
    testing::TestFrame f(4, 2);
    const ChromaKey blue = makeChromaKey(MarkerColor::Blue, 0.1F, 0.5F);
    const ChromaKey green = makeChromaKey(MarkerColor::Green, 0.1F, 0.5F);
    auto weight = [&](testing::Rgb c, const ChromaKey& k) {
        f.clear(c);
        const FrameView v = f.view();
        return keyWeight(k, v.plane[0][1], v.plane[0][3]);
    };
    EXPECT_GT(weight(testing::kBluePaint, blue), 0.9F);
    EXPECT_EQ(weight(testing::kBluePaint, green), 0.0F);
    EXPECT_GT(weight(testing::kGreenPaint, green), 0.5F);
    EXPECT_EQ(weight(testing::kGreenPaint, blue), 0.0F);
    EXPECT_EQ(weight(testing::kSkin, blue), 0.0F);
    EXPECT_EQ(weight(testing::kSkin, green), 0.0F);
}

TEST(CentredWindow, CoversTheNearestPixelsAndClips) {
    Rect r = centredWindow({10.3F, 20.0F}, 2, 3, 100, 100);
    EXPECT_EQ(r.x0, 10);
    EXPECT_EQ(r.x1, 12);
    EXPECT_EQ(r.y0, 19);
    EXPECT_EQ(r.y1, 22);
    r = centredWindow({10.7F, 20.0F}, 3, 1, 100, 100);
    EXPECT_EQ(r.x0, 10);
    EXPECT_EQ(r.x1, 13);
    r = centredWindow({1.0F, 98.0F}, 10, 10, 100, 100);
    EXPECT_EQ(r.x0, 0);
    EXPECT_EQ(r.y1, 100);
    EXPECT_TRUE(centredWindow({-50.0F, 5.0F}, 10, 10, 100, 100).empty());
}

TEST(WindowMoments, CentroidOfAntiAliasedDot) {
    testing::TestFrame f(64, 48);
    const ChromaKey blue = makeChromaKey(MarkerColor::Blue, 0.1F, 0.5F);
    for (float cx : {20.0F, 20.25F, 20.5F, 21.3F}) {
        for (float cy : {24.0F, 23.6F}) {
            f.clear();
            f.draw({{cx, cy}, 4.0, testing::kBluePaint});
            const FrameView v = f.view();
            const WindowMoments m = windowMomentsScalar(v, Rect{8, 12, 34, 36}, blue);
            ASSERT_GT(m.mass, 20.0);
            EXPECT_NEAR(m.sum_x / m.mass, cx, 0.1) << cx;
            EXPECT_NEAR(m.sum_y / m.mass, cy, 0.1) << cy;
        }
    }
}

// The same image in every pixel format gives the same moments.
TEST(WindowMoments, AllFormatsAgree) {
    const int w = 40, h = 30;
    std::mt19937 rng(3);
    std::uniform_int_distribution<int> byte(0, 255);
    // 4:2:0 content: chroma constant over 2x2 blocks, so every format holds the same image.
    std::vector<std::uint8_t> u((w / 2) * (h / 2)), v((w / 2) * (h / 2)), y(w * h);
    for (auto& s : u) s = static_cast<std::uint8_t>(byte(rng));
    for (auto& s : v) s = static_cast<std::uint8_t>(byte(rng));
    for (auto& s : y) s = static_cast<std::uint8_t>(byte(rng));
    std::vector<std::uint8_t> yuyv(w * h * 2), u422(w / 2 * h), v422(w / 2 * h), nv12(w * h / 2);
    for (int r = 0; r < h; ++r) {
        for (int c = 0; c < w / 2; ++c) {
            const std::uint8_t uu = u[(r / 2) * (w / 2) + c], vv = v[(r / 2) * (w / 2) + c];
            std::uint8_t* p = &yuyv[(r * w + 2 * c) * 2];
            p[0] = y[r * w + 2 * c];
            p[1] = uu;
            p[2] = y[r * w + 2 * c + 1];
            p[3] = vv;
            u422[r * (w / 2) + c] = uu;
            v422[r * (w / 2) + c] = vv;
            if (r % 2 == 0) {
                nv12[(r / 2) * w + 2 * c] = uu;
                nv12[(r / 2) * w + 2 * c + 1] = vv;
            }
        }
    }
    FrameView fy{PixelFormat::Yuyv, w, h, {yuyv.data()}, {w * 2}};
    FrameView f422{PixelFormat::Yuv422p, w, h, {y.data(), u422.data(), v422.data()},
                   {w, w / 2, w / 2}};
    FrameView f420{PixelFormat::Yuv420p, w, h, {y.data(), u.data(), v.data()}, {w, w / 2, w / 2}};
    FrameView fnv{PixelFormat::Nv12, w, h, {y.data(), nv12.data()}, {w, w}};
    const ChromaKey k = makeChromaKey(MarkerColor::Green, -0.3F, 0.3F);
    for (const Rect& r : {Rect{0, 0, w, h}, Rect{3, 5, 18, 22}, Rect{1, 1, 2, 2}}) {
        const WindowMoments a = windowMomentsScalar(fy, r, k);
        ASSERT_GT(a.mass, 0.0);
        for (const FrameView* f : {&f422, &f420, &fnv}) {
            const WindowMoments b = windowMomentsScalar(*f, r, k);
            EXPECT_DOUBLE_EQ(a.mass, b.mass);
            EXPECT_DOUBLE_EQ(a.sum_x, b.sum_x);
            EXPECT_DOUBLE_EQ(a.sum_y, b.sum_y);
        }
    }
}

TEST(KeyWindow, MatchesMoments) {
    testing::TestFrame f(32, 32);
    f.draw({{15.2F, 16.7F}, 5.0, testing::kGreenPaint});
    const FrameView v = f.view();
    const ChromaKey g = makeChromaKey(MarkerColor::Green, 0.1F, 0.5F);
    const Rect r{4, 6, 27, 29};
    std::vector<float> img(r.width() * r.height());
    keyWindow(v, r, g, img.data(), r.width());
    double mass = 0, sx = 0;
    for (int y = 0; y < r.height(); ++y)
        for (int x = 0; x < r.width(); ++x) {
            mass += img[y * r.width() + x];
            sx += img[y * r.width() + x] * (x + r.x0);
        }
    const WindowMoments m = windowMomentsScalar(v, r, g);
    EXPECT_NEAR(mass, m.mass, 1e-9);
    EXPECT_NEAR(sx, m.sum_x, 1e-5 * m.sum_x);
}

// scaleKey multiplies the chroma distance and leaves the thresholds alone.
TEST(ScaleKey, MultipliesTheDistance) {
    std::mt19937 rng(11);
    std::uniform_int_distribution<int> byte(16, 240);
    for (MarkerColor c : {MarkerColor::Blue, MarkerColor::Green}) {
        const ChromaKey k = makeChromaKey(c, 0.1F, 0.5F);
        for (float s : {0.4F, 1.0F, 1.7F, 2.5F}) {
            const ChromaKey ks = scaleKey(k, s);
            for (int i = 0; i < 2000; ++i) {
                const int y = byte(rng), u = byte(rng), v = byte(rng);
                // The thesis' distance d from its weight with thresholds 0 and 1 (unclamped
                // there for |d| < 1: pick those), then scaled.
                const double d = thesisWeight(c, y, u, v, -1.0, 1.0) * 2.0 - 1.0;
                if (std::abs(d) > 0.99) continue;
                const double want = std::clamp((s * d - 0.1) / 0.4, 0.0, 1.0);
                EXPECT_NEAR(keyWeight(ks, static_cast<std::uint8_t>(u),
                                      static_cast<std::uint8_t>(v)),
                            want, 1e-4)
                    << "s=" << s << " u=" << u << " v=" << v;
            }
        }
        const ChromaKey same = scaleKey(k, 1.0F);
        EXPECT_FLOAT_EQ(same.a, k.a);
        EXPECT_FLOAT_EQ(same.b, k.b);
        EXPECT_NEAR(same.c, k.c, 1e-5);
    }
}

testing::Rgb scaled(testing::Rgb c, double g) { return {c.r * g, c.g * g, c.b * g}; }

// The skin's luma around a window: a dot in the middle and a dark band over a quarter of
// the border (the background past the face's edge) do not pull it down; every format agrees.
TEST(WindowSkinLuma, IsTheSkinsLuma) {
    testing::TestFrame f(64, 48);
    const testing::Rgb skin = testing::kSkin;
    const double want = (65.481 * skin.r + 128.553 * skin.g + 24.966 * skin.b) / 255.0 / 219.0;
    f.clear();
    f.draw({{32.0F, 24.0F}, 5.0, testing::kBluePaint});
    const Rect r{20, 12, 44, 36};
    EXPECT_NEAR(windowSkinLuma(f.view(), r), want, 1.0 / 219.0);
    f.draw({{-40.0F, 24.0F}, 62.5, {30, 28, 26}});  // dark up to x = 21..22 of the window
    EXPECT_NEAR(windowSkinLuma(f.view(), r), want, 1.0 / 219.0);
    f.clear(scaled(skin, 0.5));
    EXPECT_NEAR(windowSkinLuma(f.view(), r), 0.5 * want, 1.0 / 219.0);
    // Planar formats: the same luma plane.
    const FrameView yuyv = f.view();
    std::vector<std::uint8_t> y(64 * 48);
    for (int i = 0; i < 64 * 48; ++i) y[i] = yuyv.plane[0][2 * i];
    std::vector<std::uint8_t> chroma(64 * 48, 128);
    const FrameView planar{PixelFormat::Yuv422p, 64, 48, {y.data(), chroma.data(), chroma.data()},
                           {64, 32, 32}};
    EXPECT_EQ(windowSkinLuma(planar, r), windowSkinLuma(yuyv, r));
    EXPECT_EQ(windowSkinLuma(yuyv, Rect{5, 5, 5, 9}), 0.0F);     // empty
    EXPECT_GT(windowSkinLuma(yuyv, Rect{5, 5, 6, 6}), 0.0F);     // one pixel
}

// Window-luma keying: a dot on skin keys the same at 40 %, 60 % and 140 % of the light (the
// thesis' key loses mass in the dark); the gain is limited to kMaxKeyGain.
TEST(WindowLumaKey, SameDotUnderADarkerOrBrighterLight) {
    testing::TestFrame f(64, 48);
    const Rect r{20, 12, 44, 36};
    const ChromaKey green = makeChromaKey(MarkerColor::Green, 0.1F, 0.5F);
    auto moments = [&](double gain, bool normalise) {
        f.clear(scaled(testing::kSkin, gain));
        f.draw({{31.6F, 24.3F}, 4.5, scaled(testing::kGreenPaint, gain)});
        const FrameView v = f.view();
        const ChromaKey k = normalise ? windowLumaKey(green, windowSkinLuma(v, r), 0.5F) : green;
        return windowMomentsScalar(v, r, k);
    };
    const WindowMoments ref = moments(1.0, true);
    ASSERT_GT(ref.mass, 30.0);
    for (double g : {0.4, 0.6, 1.4}) {
        const WindowMoments m = moments(g, true);
        EXPECT_NEAR(m.mass, ref.mass, 0.03 * ref.mass) << g;
        EXPECT_NEAR(m.sum_x / m.mass, 31.6, 0.1) << g;
        EXPECT_NEAR(m.sum_y / m.mass, 24.3, 0.1) << g;
    }
    EXPECT_LT(moments(0.4, false).mass, 0.8 * moments(1.0, false).mass);
    // Limits: reference / luma is clamped to [1 / kMaxKeyGain, kMaxKeyGain].
    const ChromaKey dark = windowLumaKey(green, 0.01F, 0.5F);
    EXPECT_FLOAT_EQ(dark.a, green.a * kMaxKeyGain);
    const ChromaKey bright = windowLumaKey(green, 1.0F, 0.2F);
    EXPECT_FLOAT_EQ(bright.a, green.a / kMaxKeyGain);
    const ChromaKey at = windowLumaKey(green, 0.25F, 0.5F);
    EXPECT_FLOAT_EQ(at.b, green.b * 2.0F);
}

}  // namespace
}  // namespace facebox
