// The vectorised chroma kernels against the scalar reference: every kernel this CPU can run,
// every pixel format, random and realistic frames, odd and tiny and whole-frame windows,
// windows cut by each frame edge, awkward frame widths and padded strides. "Same" means the
// issue's bar: centroid within 1e-4 px, mass within 1e-5 relative. Also checks that the
// kernel picked at start-up is the one this machine should run (NEON on aarch64, AVX2 on x86
// with AVX2), and prints it, so a cross run under qemu shows what it exercised.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <iostream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "pipeline/chroma_key.hpp"
#include "test_frames.hpp"

namespace facebox {
namespace {

constexpr PixelFormat kFormats[] = {PixelFormat::Yuyv, PixelFormat::Yuv422p, PixelFormat::Yuv420p,
                                    PixelFormat::Nv12};

const char* formatName(PixelFormat f) {
    switch (f) {
        case PixelFormat::Yuyv:
            return "yuyv";
        case PixelFormat::Yuv422p:
            return "yuv422p";
        case PixelFormat::Yuv420p:
            return "yuv420p";
        case PixelFormat::Nv12:
            return "nv12";
    }
    return "?";
}

// Keys that leave many pixels between 0 and 1 on random bytes, the tracker's own, and its
// window-luma keys at both gain limits (scaled coefficients, the same kernels).
std::vector<ChromaKey> testKeys() {
    return {makeChromaKey(MarkerColor::Blue, 0.1F, 0.5F),
            makeChromaKey(MarkerColor::Green, 0.1F, 0.5F),
            makeChromaKey(MarkerColor::Green, -0.3F, 0.3F),
            makeChromaKey(MarkerColor::Blue, -1.0F, 1.5F),
            windowLumaKey(makeChromaKey(MarkerColor::Blue, 0.1F, 0.5F), 0.05F, 0.5F),
            windowLumaKey(makeChromaKey(MarkerColor::Green, 0.1F, 0.5F), 0.93F, 0.3F)};
}

// The vectorised kernels (everything available but the scalar reference itself).
const std::vector<ChromaKernels>& vectorKernels() {
    static const std::vector<ChromaKernels> kernels = [] {
        const auto all = availableChromaKernels();
        return std::vector<ChromaKernels>(all.begin() + 1, all.end());
    }();
    return kernels;
}

// A frame in one pixel format whose planes sit in tightly sized buffers: no slack after the
// last row, so a kernel reading past the frame shows up under AddressSanitizer. Every byte,
// row padding included, starts random.
class OwnedFrame {
  public:
    OwnedFrame(PixelFormat format, int w, int h, int pad, std::mt19937& rng) {
        view_.format = format;
        view_.width = w;
        view_.height = h;
        const int chroma_rows =
            format == PixelFormat::Yuv420p || format == PixelFormat::Nv12 ? (h + 1) / 2 : h;
        if (format == PixelFormat::Yuyv) {
            addPlane(0, 2 * w, h, pad, rng);
        } else {
            addPlane(0, w, h, pad, rng);
            if (format == PixelFormat::Nv12) {
                addPlane(1, w, chroma_rows, pad, rng);
            } else {
                addPlane(1, w / 2, chroma_rows, pad, rng);
                addPlane(2, w / 2, chroma_rows, pad, rng);
            }
        }
    }

    // Writes chroma sample k of pixel row y (4:2:0 formats keep their even rows' samples).
    void setChroma(int k, int y, std::uint8_t u, std::uint8_t v) {
        std::uint8_t* p[3] = {buf_[0].data(), buf_[1].data(), buf_[2].data()};
        const int* s = view_.stride;
        switch (view_.format) {
            case PixelFormat::Yuyv:
                p[0][y * s[0] + 4 * k + 1] = u;
                p[0][y * s[0] + 4 * k + 3] = v;
                return;
            case PixelFormat::Yuv422p:
                p[1][y * s[1] + k] = u;
                p[2][y * s[2] + k] = v;
                return;
            case PixelFormat::Yuv420p:
                if (y % 2 != 0) return;
                p[1][y / 2 * s[1] + k] = u;
                p[2][y / 2 * s[2] + k] = v;
                return;
            case PixelFormat::Nv12:
                if (y % 2 != 0) return;
                p[1][y / 2 * s[1] + 2 * k] = u;
                p[1][y / 2 * s[1] + 2 * k + 1] = v;
                return;
        }
    }

    // The view points into the buffers: moving keeps them, copying would not.
    OwnedFrame(const OwnedFrame&) = delete;
    OwnedFrame& operator=(const OwnedFrame&) = delete;
    OwnedFrame(OwnedFrame&&) = default;
    OwnedFrame& operator=(OwnedFrame&&) = default;

    [[nodiscard]] const FrameView& view() const { return view_; }

  private:
    void addPlane(int i, int row_bytes, int rows, int pad, std::mt19937& rng) {
        view_.stride[i] = row_bytes + pad;
        buf_[i].resize(static_cast<std::size_t>(view_.stride[i]) * (rows - 1) + row_bytes);
        std::uniform_int_distribution<int> byte(0, 255);
        for (auto& b : buf_[i]) b = static_cast<std::uint8_t>(byte(rng));
        view_.plane[i] = buf_[i].data();
    }

    FrameView view_;
    std::vector<std::uint8_t> buf_[3];
};

// The chroma of a YUYV test frame copied into a frame of another format.
OwnedFrame convertFrame(testing::TestFrame& src, PixelFormat format, int pad, std::mt19937& rng) {
    const FrameView s = src.view();
    OwnedFrame f(format, s.width, s.height, pad, rng);
    for (int y = 0; y < s.height; ++y) {
        const std::uint8_t* row = s.plane[0] + static_cast<std::ptrdiff_t>(y) * s.stride[0];
        for (int k = 0; k < s.width / 2; ++k) f.setChroma(k, y, row[4 * k + 1], row[4 * k + 3]);
    }
    return f;
}

std::string describe(const ChromaKernels& k, const FrameView& f, const Rect& r, int key) {
    std::ostringstream s;
    s << k.name << " " << formatName(f.format) << " " << f.width << "x" << f.height << " strides "
      << f.stride[0] << "/" << f.stride[1] << " window [" << r.x0 << "," << r.x1 << ")x[" << r.y0
      << "," << r.y1 << ") key " << key;
    return s.str();
}

::testing::AssertionResult sameMoments(const WindowMoments& ref, const WindowMoments& got) {
    const double dm = std::abs(got.mass - ref.mass);
    if (!(dm <= 1e-5 * ref.mass || (ref.mass == 0.0 && dm <= 1e-9))) {
        return ::testing::AssertionFailure() << "mass " << got.mass << " vs " << ref.mass;
    }
    if (ref.mass > 0.0) {
        const double dx = got.sum_x / got.mass - ref.sum_x / ref.mass;
        const double dy = got.sum_y / got.mass - ref.sum_y / ref.mass;
        if (!(std::abs(dx) <= 1e-4 && std::abs(dy) <= 1e-4)) {
            return ::testing::AssertionFailure()
                   << "centroid off by (" << dx << ", " << dy << ") px, mass " << ref.mass;
        }
    }
    return ::testing::AssertionSuccess();
}

// Every vectorised kernel against the reference on one window, for every given key. Reports
// the first mismatch and returns false, so a broken kernel fails a test once, not 10^5 times.
bool checkWindow(const FrameView& f, const Rect& r, const std::vector<ChromaKey>& keys) {
    for (std::size_t ki = 0; ki < keys.size(); ++ki) {
        const WindowMoments ref = windowMomentsScalar(f, r, keys[ki]);
        for (const ChromaKernels& k : vectorKernels()) {
            const ::testing::AssertionResult same = sameMoments(ref, k.moments(f, r, keys[ki]));
            if (!same) {
                ADD_FAILURE() << describe(k, f, r, static_cast<int>(ki)) << ": " << same.message();
                return false;
            }
        }
    }
    return true;
}

TEST(ChromaSimd, ReportsActiveKernel) {
    const ChromaKernels& active = activeChromaKernels();
    std::cout << "chroma kernel: " << active.name << "\n";
    std::cout << "chroma kernels available:";
    for (const ChromaKernels& k : availableChromaKernels()) std::cout << " " << k.name;
    std::cout << std::endl;
    const char* forced = std::getenv("FACEBOX_KERNEL");
    if (forced != nullptr && *forced != '\0') {  // a deliberate choice: check it was honoured
        EXPECT_STREQ(active.name, forced);
        return;
    }
#if defined(__aarch64__)
    EXPECT_STRNE(active.name, "scalar") << "aarch64 must run the NEON kernel";
    EXPECT_STREQ(active.name, "neon");
#elif defined(__x86_64__)
    if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) {
        EXPECT_STREQ(active.name, "avx2");
    } else if (__builtin_cpu_supports("sse4.1")) {
        EXPECT_STREQ(active.name, "sse4.1");
    }
#endif
}

TEST(ChromaSimd, AvailableKernelsStartWithScalar) {
    const auto all = availableChromaKernels();
    ASSERT_FALSE(all.empty());
    EXPECT_STREQ(all[0].name, "scalar");
    EXPECT_EQ(all[0].moments, &windowMomentsScalar);
    bool active_listed = false;
    for (std::size_t i = 0; i < all.size(); ++i) {
        active_listed = active_listed || &all[i] == &activeChromaKernels();
        for (std::size_t j = 0; j < i; ++j) EXPECT_STRNE(all[i].name, all[j].name);
    }
    EXPECT_TRUE(active_listed) << "the active kernel must be one of the available entries";
#if defined(__x86_64__) || defined(__aarch64__)
    EXPECT_GE(all.size(), 2U) << "no vectorised kernel on this CPU";
#endif
}

// Uniform random bytes; widths 1..70 at even and odd starts, against both side edges, on
// full-height, top, bottom and single-row bands, with tight and padded strides.
TEST(ChromaSimd, RandomBytesEveryFormatAndWidth) {
    std::mt19937 rng(11);
    const std::vector<ChromaKey> keys = testKeys();
    const int w = 158, h = 38;  // 158: not a multiple of any vector width
    for (PixelFormat format : kFormats) {
        for (int pad : {0, 13}) {
            const OwnedFrame frame(format, w, h, pad, rng);
            for (int width = 1; width <= 70; ++width) {
                for (int x0 : {0, 1, 2, 3, 17, w - width - 1, w - width}) {
                    for (auto [y0, y1] : {std::pair{0, h}, {0, 5}, {h - 3, h}, {10, 11}}) {
                        const Rect r{x0, y0, x0 + width, y1};
                        if (!checkWindow(frame.view(), r, keys)) return;
                    }
                }
            }
        }
    }
}

// Windows of tracker sizes centred on and beyond every edge and corner, clipped as the
// tracker clips them; random and dotted frames.
TEST(ChromaSimd, WindowsCutByEveryEdgeAndCorner) {
    std::mt19937 rng(12);
    const std::vector<ChromaKey> keys = testKeys();
    const int w = 202, h = 98;
    testing::TestFrame dots(w, h);
    for (Vec2 c : {Vec2{1.2F, 1.7F}, Vec2{200.6F, 3.1F}, Vec2{2.5F, 96.3F}, Vec2{199.9F, 96.8F},
                   Vec2{100.3F, 0.4F}, Vec2{0.2F, 50.5F}, Vec2{201.0F, 60.2F}}) {
        dots.draw({c, 4.5, c.x < 100.0F ? testing::kBluePaint : testing::kGreenPaint});
    }
    const float xs[] = {-30.0F, -8.3F,  -1.0F,  0.0F,   0.5F,   3.7F,
                        101.0F, 197.2F, 201.0F, 201.5F, 205.0F, 230.0F};
    const float ys[] = {-40.0F, -7.6F, -0.5F, 0.0F, 2.2F, 49.0F, 95.5F, 97.0F, 104.0F, 130.0F};
    for (PixelFormat format : kFormats) {
        for (int source = 0; source < 2; ++source) {
            const OwnedFrame frame =
                source == 0 ? OwnedFrame(format, w, h, 6, rng) : convertFrame(dots, format, 0, rng);
            for (auto [ww, wh] : {std::pair{16, 16}, {33, 17}, {48, 64}, {7, 70}}) {
                for (float x : xs) {
                    for (float y : ys) {
                        const Rect r = centredWindow({x, y}, ww, wh, w, h);
                        if (!r.empty() && !checkWindow(frame.view(), r, keys)) return;
                    }
                }
            }
        }
    }
}

TEST(ChromaSimd, TinyAndHugeWindows) {
    std::mt19937 rng(13);
    const std::vector<ChromaKey> keys = testKeys();
    for (PixelFormat format : kFormats) {
        const OwnedFrame small(format, 34, 6, 0, rng);
        for (int y = 0; y < 6; ++y) {
            for (int x = 0; x < 34; ++x) {
                if (!checkWindow(small.view(), Rect{x, y, x + 1, y + 1}, keys)) return;
            }
        }
        const OwnedFrame big(format, 1920, 1080, 0, rng);
        for (const Rect& r : {Rect{0, 0, 1, 1}, Rect{1919, 0, 1920, 1}, Rect{0, 1079, 1, 1080},
                              Rect{1919, 1079, 1920, 1080}, Rect{1918, 1078, 1920, 1080}}) {
            if (!checkWindow(big.view(), r, keys)) return;
        }
        // The whole frame: ~2 M pixels summed in float chunks must still hold the bar.
        if (!checkWindow(big.view(), Rect{0, 0, 1920, 1080}, {keys[0], keys[2]})) return;
    }
}

// Frame widths that are not multiples of 16 (nor of 8 or 4) and strides longer than a row.
TEST(ChromaSimd, FrameWidthsAndPaddedStrides) {
    std::mt19937 rng(14);
    const std::vector<ChromaKey> keys = testKeys();
    for (PixelFormat format : kFormats) {
        for (int w : {2, 4, 6, 18, 30, 34, 126, 1282}) {
            for (int pad : {0, 1, 7, 64}) {
                const int h = w > 200 ? 9 : 7;
                const OwnedFrame frame(format, w, h, pad, rng);
                if (!checkWindow(frame.view(), Rect{0, 0, w, h}, keys)) return;
                if (!checkWindow(frame.view(), Rect{std::max(0, w - 33), 1, w, h}, keys)) return;
                if (!checkWindow(frame.view(), Rect{w - 1, 0, w, h}, keys)) return;
                if (!checkWindow(frame.view(), Rect{std::max(0, w - 2), 2, w - 1, 3}, keys)) return;
            }
        }
    }
}

// A 1280x720 face-like frame: skin with blue and green dots (some on the edges), windows of
// the tracker's sizes centred on and near each dot, both marker keys.
TEST(ChromaSimd, RealisticDotFrames) {
    std::mt19937 rng(15);
    std::uniform_real_distribution<float> ux(-3.0F, 1283.0F), uy(-3.0F, 723.0F);
    std::uniform_real_distribution<float> jitter(-5.0F, 5.0F);
    testing::TestFrame src(1280, 720);
    std::vector<Vec2> centres;
    for (int i = 0; i < 40; ++i) centres.push_back({ux(rng), uy(rng)});
    for (std::size_t i = 0; i < centres.size(); ++i) {
        src.draw({centres[i], 3.0 + 0.1 * static_cast<double>(i % 20),
                  i % 2 == 0 ? testing::kBluePaint : testing::kGreenPaint});
    }
    const std::vector<ChromaKey> keys = {makeChromaKey(MarkerColor::Blue, 0.1F, 0.5F),
                                         makeChromaKey(MarkerColor::Green, 0.1F, 0.5F)};
    for (PixelFormat format : kFormats) {
        const OwnedFrame frame =
            convertFrame(src, format, format == PixelFormat::Yuyv ? 0 : 32, rng);
        for (Vec2 c : centres) {
            for (auto [ww, wh] : {std::pair{16, 16}, {32, 32}, {48, 64}, {31, 47}}) {
                for (Vec2 at : {c, Vec2{c.x + jitter(rng), c.y + jitter(rng)}}) {
                    const Rect r = centredWindow(at, ww, wh, 1280, 720);
                    if (!r.empty() && !checkWindow(frame.view(), r, keys)) return;
                }
            }
        }
    }
}

}  // namespace
}  // namespace facebox
