// MJPEG decoding: JPEGs made here with TurboJPEG from known YUV planes (4:2:2, 4:2:0, 4:4:4,
// grey) decode back close to them; full-range JFIF is rescaled to BT.601 limited range;
// truncated and corrupt JPEGs are Corrupt (never fatal) and the decoder goes on with the next
// good frame, into the same storage (no allocation after the first frame).
#include <gtest/gtest.h>
#include <turbojpeg.h>

#include <cmath>
#include <cstdlib>
#include <vector>

#include "hal/mjpeg_decoder.hpp"

namespace facebox {
namespace {

// Smooth test planes (JPEG keeps smooth content nearly exact at high quality).
struct YuvImage {
    int width = 0;
    int height = 0;
    int cw = 0;
    int ch = 0;
    std::vector<std::uint8_t> y, u, v;
};

YuvImage pattern(int width, int height, int subsamp) {
    YuvImage im;
    im.width = width;
    im.height = height;
    im.cw = tjPlaneWidth(1, width, subsamp);
    im.ch = tjPlaneHeight(1, height, subsamp);
    im.y.resize(static_cast<std::size_t>(width) * height);
    for (int r = 0; r < height; ++r) {
        for (int c = 0; c < width; ++c) {
            im.y[r * width + c] =
                static_cast<std::uint8_t>(40 + (c * 150) / width + (r * 50) / height);
        }
    }
    if (subsamp == TJSAMP_GRAY) return im;
    im.u.resize(static_cast<std::size_t>(im.cw) * im.ch);
    im.v.resize(im.u.size());
    for (int r = 0; r < im.ch; ++r) {
        for (int c = 0; c < im.cw; ++c) {
            im.u[r * im.cw + c] = static_cast<std::uint8_t>(90 + (c * 80) / im.cw);
            im.v[r * im.cw + c] = static_cast<std::uint8_t>(170 - (r * 70) / im.ch);
        }
    }
    return im;
}

std::vector<std::uint8_t> compress(const YuvImage& im, int subsamp, int quality = 98) {
    tjhandle h = tjInitCompress();
    const unsigned char* planes[3] = {im.y.data(), im.u.empty() ? nullptr : im.u.data(),
                                      im.v.empty() ? nullptr : im.v.data()};
    unsigned char* jpeg = nullptr;
    unsigned long size = 0;
    const int rc = tjCompressFromYUVPlanes(h, planes, im.width, nullptr, im.height, subsamp, &jpeg,
                                           &size, quality, 0);
    EXPECT_EQ(rc, 0) << tjGetErrorStr2(h);
    std::vector<std::uint8_t> out(jpeg, jpeg + size);
    tjFree(jpeg);
    tjDestroy(h);
    return out;
}

// Mean and max absolute difference of a decoded plane against the expected one.
void expectClose(const std::uint8_t* got, int stride, const std::vector<std::uint8_t>& want, int w,
                 int h, double mean_tol, int max_tol, const char* what) {
    double sum = 0;
    int worst = 0;
    for (int r = 0; r < h; ++r) {
        for (int c = 0; c < w; ++c) {
            const int d = std::abs(got[r * stride + c] - want[r * w + c]);
            sum += d;
            worst = std::max(worst, d);
        }
    }
    EXPECT_LT(sum / (w * h), mean_tol) << what;
    EXPECT_LE(worst, max_tol) << what;
}

class MjpegSubsampling : public ::testing::TestWithParam<int> {};

TEST_P(MjpegSubsampling, DecodesToPlanesCloseToTheSource) {
    const int subsamp = GetParam();
    const YuvImage im = pattern(160, 96, subsamp);
    const auto jpeg = compress(im, subsamp);
    MjpegDecoder dec(MjpegOptions{.full_range = false});
    std::vector<std::uint8_t> storage;
    FrameView f;
    ASSERT_EQ(dec.decode(jpeg.data(), jpeg.size(), storage, f), MjpegStatus::Ok) << dec.lastError();
    EXPECT_EQ(f.format, subsamp == TJSAMP_422 ? PixelFormat::Yuv422p : PixelFormat::Yuv420p);
    EXPECT_EQ(f.width, 160);
    EXPECT_EQ(f.height, 96);
    EXPECT_EQ(f.stride[1], 80);
    expectClose(f.plane[0], f.stride[0], im.y, 160, 96, 1.0, 6, "Y");
    expectClose(f.plane[1], f.stride[1], im.u, im.cw, im.ch, 1.0, 6, "U");
    expectClose(f.plane[2], f.stride[2], im.v, im.cw, im.ch, 1.0, 6, "V");
}

INSTANTIATE_TEST_SUITE_P(Camera, MjpegSubsampling, ::testing::Values(TJSAMP_422, TJSAMP_420),
                         [](const auto& info) {
                             return info.param == TJSAMP_422 ? "s422" : "s420";
                         });

TEST(Mjpeg, FullRangeIsRescaledToLimited) {
    YuvImage im = pattern(64, 32, TJSAMP_422);
    std::fill(im.y.begin(), im.y.end(), 255);
    std::fill(im.u.begin(), im.u.end(), 0);
    std::fill(im.v.begin(), im.v.end(), 128);
    const auto jpeg = compress(im, TJSAMP_422, 100);
    MjpegDecoder dec;  // JFIF default
    std::vector<std::uint8_t> storage;
    FrameView f;
    ASSERT_EQ(dec.decode(jpeg.data(), jpeg.size(), storage, f), MjpegStatus::Ok);
    EXPECT_NEAR(f.plane[0][100], 235, 1);  // Y 255 -> 235
    EXPECT_NEAR(f.plane[1][10], 16, 1);    // Cb 0 -> 16
    EXPECT_NEAR(f.plane[2][10], 128, 1);   // neutral stays neutral
}

TEST(Mjpeg, FourFourFourIsFilteredOntoEvenPixels) {
    const YuvImage im = pattern(64, 32, TJSAMP_444);
    const auto jpeg = compress(im, TJSAMP_444);
    MjpegDecoder dec(MjpegOptions{.full_range = false});
    std::vector<std::uint8_t> storage;
    FrameView f;
    ASSERT_EQ(dec.decode(jpeg.data(), jpeg.size(), storage, f), MjpegStatus::Ok) << dec.lastError();
    EXPECT_EQ(f.format, PixelFormat::Yuv422p);
    std::vector<std::uint8_t> want(32 * 32);
    for (int r = 0; r < 32; ++r) {
        for (int k = 0; k < 32; ++k) {
            const int x = 2 * k;
            const auto* row = &im.u[r * 64];
            want[r * 32 + k] = static_cast<std::uint8_t>(
                (row[x > 0 ? x - 1 : 0] + 2 * row[x] + row[std::min(x + 1, 63)] + 2) / 4);
        }
    }
    expectClose(f.plane[1], f.stride[1], want, 32, 32, 1.0, 6, "U 4:4:4 -> 4:2:2");
}

TEST(Mjpeg, GreyGetsNeutralChroma) {
    const YuvImage im = pattern(64, 32, TJSAMP_GRAY);
    const auto jpeg = compress(im, TJSAMP_GRAY);
    MjpegDecoder dec(MjpegOptions{.full_range = false});
    std::vector<std::uint8_t> storage;
    FrameView f;
    ASSERT_EQ(dec.decode(jpeg.data(), jpeg.size(), storage, f), MjpegStatus::Ok) << dec.lastError();
    EXPECT_EQ(f.format, PixelFormat::Yuv420p);
    EXPECT_EQ(f.plane[1][5], 128);
    EXPECT_EQ(f.plane[2][17], 128);
    expectClose(f.plane[0], f.stride[0], im.y, 64, 32, 1.0, 6, "Y");
}

TEST(Mjpeg, UnsupportedSubsamplingIsSaid) {
    const YuvImage im = pattern(64, 32, TJSAMP_411);
    const auto jpeg = compress(im, TJSAMP_411);
    MjpegDecoder dec;
    std::vector<std::uint8_t> storage;
    FrameView f;
    EXPECT_EQ(dec.decode(jpeg.data(), jpeg.size(), storage, f), MjpegStatus::Unsupported);
    EXPECT_NE(dec.lastError().find("4:1:1"), std::string::npos);
}

// The header's size is checked before the planes are allocated: a corrupt frame claiming
// 60000x60000 must not cost 5 GB.
TEST(Mjpeg, HugeHeaderSizeIsRefusedBeforeAllocating) {
    const YuvImage im = pattern(64, 32, TJSAMP_422);
    auto jpeg = compress(im, TJSAMP_422);
    // SOF0/SOF2 marker: FF C0/C2, length (2), precision (1), height (2), width (2).
    bool patched = false;
    for (std::size_t i = 2; i + 9 < jpeg.size(); ++i) {
        if (jpeg[i] == 0xFF && (jpeg[i + 1] == 0xC0 || jpeg[i + 1] == 0xC2)) {
            jpeg[i + 5] = 0xEA;  // height 60000
            jpeg[i + 6] = 0x60;
            jpeg[i + 7] = 0xEA;  // width 60000
            jpeg[i + 8] = 0x60;
            patched = true;
            break;
        }
    }
    ASSERT_TRUE(patched);
    MjpegDecoder dec;
    std::vector<std::uint8_t> storage;
    FrameView f;
    EXPECT_EQ(dec.decode(jpeg.data(), jpeg.size(), storage, f), MjpegStatus::Corrupt);
    EXPECT_NE(dec.lastError().find("60000x60000"), std::string::npos) << dec.lastError();
    EXPECT_EQ(storage.capacity(), 0U);
}

TEST(Mjpeg, CorruptFramesAreSkippedAndTheNextGoodOneDecodes) {
    const YuvImage im = pattern(160, 96, TJSAMP_422);
    const auto good = compress(im, TJSAMP_422);
    MjpegDecoder dec(MjpegOptions{.full_range = false});
    std::vector<std::uint8_t> storage;
    FrameView f;
    ASSERT_EQ(dec.decode(good.data(), good.size(), storage, f), MjpegStatus::Ok);
    const std::uint8_t* first = storage.data();
    const std::size_t capacity = storage.capacity();

    // Cut off mid-transfer (the usual USB failure).
    FrameView untouched = f;
    EXPECT_EQ(dec.decode(good.data(), good.size() / 2, storage, f), MjpegStatus::Corrupt);
    EXPECT_NE(dec.lastError().find("truncated"), std::string::npos) << dec.lastError();
    EXPECT_EQ(f.plane[0], untouched.plane[0]);
    // Not a JPEG at all.
    std::vector<std::uint8_t> junk(good.size(), 0x5A);
    EXPECT_EQ(dec.decode(junk.data(), junk.size(), storage, f), MjpegStatus::Corrupt);
    // Markers intact, header destroyed.
    std::vector<std::uint8_t> bad_header = good;
    for (std::size_t i = 2; i < 200 && i + 2 < bad_header.size(); ++i) bad_header[i] = 0xFF;
    EXPECT_EQ(dec.decode(bad_header.data(), bad_header.size(), storage, f), MjpegStatus::Corrupt);
    EXPECT_EQ(dec.decode(nullptr, 0, storage, f), MjpegStatus::Corrupt);
    // Damaged entropy data with the markers intact: decoded or rejected, never a crash.
    std::vector<std::uint8_t> noisy = good;
    for (std::size_t i = noisy.size() / 2; i < noisy.size() / 2 + 64; ++i) noisy[i] ^= 0x3C;
    const MjpegStatus s = dec.decode(noisy.data(), noisy.size(), storage, f);
    EXPECT_TRUE(s == MjpegStatus::Ok || s == MjpegStatus::Corrupt);

    // UVC zero padding after EOI is fine; and the good frame decodes as before.
    std::vector<std::uint8_t> padded = good;
    padded.resize(good.size() + 333, 0);
    ASSERT_EQ(dec.decode(padded.data(), padded.size(), storage, f), MjpegStatus::Ok)
        << dec.lastError();
    ASSERT_EQ(dec.decode(good.data(), good.size(), storage, f), MjpegStatus::Ok);
    expectClose(f.plane[0], f.stride[0], im.y, 160, 96, 1.0, 6, "Y after corrupt frames");
    EXPECT_EQ(storage.data(), first);  // sized once, reused
    EXPECT_EQ(storage.capacity(), capacity);
}

TEST(Mjpeg, CompletenessCheck) {
    const std::uint8_t ok[] = {0xFF, 0xD8, 1, 2, 0xFF, 0xD9, 0, 0};
    const std::uint8_t cut[] = {0xFF, 0xD8, 1, 2, 3};
    EXPECT_TRUE(jpegLooksComplete(ok, sizeof ok));
    EXPECT_FALSE(jpegLooksComplete(cut, sizeof cut));
    EXPECT_FALSE(jpegLooksComplete(ok + 1, sizeof ok - 1));
}

}  // namespace
}  // namespace facebox
