// Frame sources: raw YUYV files (complete, truncated, bad specs), OpenCV image sequences, and
// the BGR -> YUYV conversion they use.
#include <gtest/gtest.h>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include "hal/camera_source.hpp"
#include "hal/frame_source.hpp"
#include "pipeline/error.hpp"

namespace facebox {
namespace {

namespace fs = std::filesystem;

fs::path tempDir(const std::string& name) {
    const fs::path d = fs::temp_directory_path() / ("facebox_test_" + name + "_" +
                                                   std::to_string(::getpid()));
    fs::remove_all(d);
    fs::create_directories(d);
    return d;
}

TEST(YuyvFile, ReadsFramesThenReportsTruncatedTail) {
    const fs::path d = tempDir("yuyv");
    const fs::path p = d / "take.yuyv";
    {
        std::ofstream out(p, std::ios::binary);
        for (int f = 0; f < 3; ++f) {
            std::string frame(8 * 4 * 2, static_cast<char>('a' + f));
            out << frame;
        }
        out << std::string(10, 'z');  // the camera was unplugged mid-frame
    }
    auto src = openSource("yuyv:" + p.string() + "@8x4", SourceOptions{});
    EXPECT_EQ(src->info().frames, 3);
    EXPECT_EQ(src->info().width, 8);
    FrameView v;
    for (int f = 0; f < 3; ++f) {
        ASSERT_EQ(src->read(v), ReadStatus::Ok);
        EXPECT_EQ(v.sequence, static_cast<std::uint64_t>(f));
        EXPECT_EQ(v.plane[0][0], 'a' + f);
        EXPECT_EQ(v.stride[0], 16);
    }
    EXPECT_EQ(src->read(v), ReadStatus::Truncated);
    EXPECT_EQ(src->read(v), ReadStatus::End);
    fs::remove_all(d);
}

TEST(YuyvFile, TimestampsFollowTheFrameRate) {
    const fs::path d = tempDir("yuyv_ts");
    const fs::path p = d / "a.yuyv";
    { std::ofstream(p, std::ios::binary) << std::string(4 * 2 * 2 * 3, '\x80'); }
    SourceOptions o;
    o.fps = 50;
    auto src = openSource("yuyv:" + p.string() + "@4x2", o);
    FrameView v;
    ASSERT_EQ(src->read(v), ReadStatus::Ok);
    ASSERT_EQ(src->read(v), ReadStatus::Ok);
    EXPECT_EQ(v.timestamp_ns, 20'000'000);
    fs::remove_all(d);
}

TEST(YuyvFile, BadSpecsAreClearErrors) {
    auto expectError = [](const std::string& spec, const std::string& part) {
        try {
            openSource(spec, SourceOptions{});
            ADD_FAILURE() << spec << " opened";
        } catch (const Error& e) {
            EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
        }
    };
    expectError("yuyv:foo.yuyv", "expected yuyv:PATH@WIDTHxHEIGHT");
    expectError("yuyv:foo.yuyv@12x", "expected yuyv:PATH@WIDTHxHEIGHT");
    expectError("yuyv:/nonexistent/x.yuyv@64x48", "cannot open");
    expectError("yuyv:/dev/null@63x48", "width must be even");
    expectError("/nonexistent/video.mp4", "no such file");
    expectError("v4l2:/dev/video0", "not supported");
}

TEST(CameraSource, ParsesEveryKindOnce) {
    using Kind = CameraSource::Kind;
    EXPECT_EQ(CameraSource::parseOrThrow("demo:").kind, Kind::Demo);
    EXPECT_EQ(CameraSource::parseOrThrow("demo").kind, Kind::Demo);
    EXPECT_EQ(CameraSource::parseOrThrow("demo").text(), "demo:");
    EXPECT_EQ(CameraSource::parseOrThrow("v4l2:/dev/video0").kind, Kind::V4l2);
    EXPECT_EQ(CameraSource::parseOrThrow("v4l2:usb:046d:0825").kind, Kind::V4l2);
    EXPECT_EQ(CameraSource::parseOrThrow("libcamera:0").kind, Kind::Libcamera);
    const CameraSource y = CameraSource::parseOrThrow("yuyv:a@b.yuyv@640x480");
    EXPECT_EQ(y.kind, Kind::Yuyv);
    EXPECT_EQ(y.path, "a@b.yuyv");
    EXPECT_EQ(y.width, 640);
    EXPECT_EQ(y.height, 480);
    EXPECT_EQ(y.text(), "yuyv:a@b.yuyv@640x480");
    const CameraSource f = CameraSource::parseOrThrow("frames/%05d.png");
    EXPECT_EQ(f.kind, Kind::File);
    EXPECT_EQ(f.path, "frames/%05d.png");
    std::string error;
    EXPECT_FALSE(CameraSource::parse("", error));
    EXPECT_FALSE(CameraSource::parse("v4l2:", error));
    EXPECT_FALSE(CameraSource::parse("libcamera:", error));
    EXPECT_FALSE(CameraSource::parse("yuyv:x@12x", error));
    EXPECT_FALSE(CameraSource::parse("a\nb", error));
    EXPECT_EQ(error, "bad source \"a\\nb\": contains a control character");
}

TEST(ColorConvert, Bt601LimitedRangeCoSitedChroma) {
    // white white black black red red red red (BGR order)
    const std::uint8_t bgr[] = {255, 255, 255, 255, 255, 255, 0, 0, 0, 0, 0, 0,
                                0, 0, 255, 0, 0, 255, 0, 0, 255, 0, 0, 255};
    std::uint8_t out[16];
    bgrToYuyv(bgr, 24, 8, 1, out);
    EXPECT_EQ(out[0], 235);  // white
    EXPECT_EQ(out[1], 128);
    EXPECT_EQ(out[4], 16);   // black
    EXPECT_EQ(out[5], 128);  // grey chroma ([1 2 1] over white, black, black)
    EXPECT_EQ(out[7], 128);
    EXPECT_EQ(out[12], 81);  // pure red: Y 81, U 90, V 240
    EXPECT_EQ(out[13], 90);
    EXPECT_EQ(out[15], 240);
    EXPECT_NE(out[9], 90);   // pair 2 mixes in the black pixel before it
}

TEST(OpenCvSource, ImageSequence) {
    const fs::path d = tempDir("seq");
    for (int i = 0; i < 4; ++i) {
        cv::Mat img(24, 32, CV_8UC3, cv::Scalar(0, 0, 255));  // red, BGR order
        img.at<cv::Vec3b>(0, 0) = cv::Vec3b(255, 255, 255);
        char name[32];
        std::snprintf(name, sizeof name, "f%03d.png", i);
        ASSERT_TRUE(cv::imwrite((d / name).string(), img));
    }
    auto src = openSource((d / "f%03d.png").string(), SourceOptions{});
    EXPECT_EQ(src->info().width, 32);
    EXPECT_EQ(src->info().height, 24);
    FrameView v;
    int n = 0;
    while (src->read(v) == ReadStatus::Ok) {
        EXPECT_EQ(v.format, PixelFormat::Yuyv);
        EXPECT_EQ(v.plane[0][0], 235);              // the white pixel
        EXPECT_EQ(v.plane[0][4 * 5 + 0], 81);       // red elsewhere
        EXPECT_EQ(v.plane[0][4 * 5 + 1], 90);
        EXPECT_EQ(v.plane[0][4 * 5 + 3], 240);
        ++n;
    }
    EXPECT_EQ(n, 4);
    fs::remove_all(d);
}

}  // namespace
}  // namespace facebox
