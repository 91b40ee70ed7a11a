// The libcamera backend: its pure decisions (source strings, camera lookup, format choice,
// plane layout, controls by name and value, frame durations), the factory branch, and the real
// library: open() of a camera that is not there is a quick NoDevice naming what libcamera sees,
// and the shared CameraManager starts and stops cleanly over repeated opens. The streaming
// tests run on the first camera libcamera lists and skip when there is none (always on the
// build machines; the VM harness loads vimc, whose RGB888 frames arrive converted to YUYV).
#include <gtest/gtest.h>
#include <poll.h>

#include <chrono>
#include <cstdlib>
#include <ctime>
#include <string>
#include <vector>

#include "hal/libcamera_camera.hpp"
#include "pipeline/error.hpp"

namespace facebox {
namespace {

using namespace libcam;

// ---- source strings and lookup ----------------------------------------------------------

TEST(LibcameraSource, IndexOrId) {
    std::string error;
    auto s = parseLibcameraSource("libcamera:0", error);
    ASSERT_TRUE(s) << error;
    EXPECT_EQ(s->index, 0U);
    EXPECT_TRUE(s->id.empty());
    s = parseLibcameraSource("libcamera:12", error);
    ASSERT_TRUE(s);
    EXPECT_EQ(s->index, 12U);
    s = parseLibcameraSource("libcamera:/base/platform/vimc.0/vimc-sensor", error);
    ASSERT_TRUE(s);
    EXPECT_FALSE(s->index);
    EXPECT_EQ(s->id, "/base/platform/vimc.0/vimc-sensor");
    // UVC ids have colons and dots in them; a digit-led id is still an id.
    s = parseLibcameraSource("libcamera:\\_SB_.PCI0.XHC_.RHUB.HS02-2:1.0-046d:0825", error);
    ASSERT_TRUE(s);
    EXPECT_EQ(s->id, "\\_SB_.PCI0.XHC_.RHUB.HS02-2:1.0-046d:0825");
    s = parseLibcameraSource("libcamera:0x1", error);
    ASSERT_TRUE(s);
    EXPECT_EQ(s->id, "0x1");
}

TEST(LibcameraSource, MalformedIsAnError) {
    for (const char* bad : {"libcamera:", "libcamera: 0", "libcamera:0 ", "libcamera:a\tb",
                            "v4l2:/dev/video0", "libcamera:99999999999999999999999"}) {
        std::string error;
        EXPECT_FALSE(parseLibcameraSource(bad, error)) << bad;
        EXPECT_NE(error.find("expected libcamera:N"), std::string::npos) << error;
    }
}

TEST(LibcameraSource, FindsByIndexOrIdAndListsWhatIsThere) {
    const std::vector<std::string> ids = {"/base/i2c/imx219@10", "/base/platform/vimc.0"};
    std::string error;
    EXPECT_EQ(findCamera(LibcameraSource{1, ""}, ids, "libcamera:1", error), 1U);
    EXPECT_EQ(findCamera(LibcameraSource{std::nullopt, "/base/platform/vimc.0"}, ids,
                         "libcamera:/base/platform/vimc.0", error),
              1U);
    EXPECT_FALSE(findCamera(LibcameraSource{2, ""}, ids, "libcamera:2", error));
    EXPECT_EQ(error,
              "libcamera:2: no camera 2; libcamera sees 0 = /base/i2c/imx219@10, "
              "1 = /base/platform/vimc.0");
    EXPECT_FALSE(findCamera(LibcameraSource{std::nullopt, "/nope"}, ids, "libcamera:/nope", error));
    EXPECT_NE(error.find("no libcamera camera with id \"/nope\""), std::string::npos);
    EXPECT_NE(error.find("0 = /base/i2c/imx219@10"), std::string::npos);
    EXPECT_FALSE(findCamera(LibcameraSource{0, ""}, {}, "libcamera:0", error));
    EXPECT_NE(error.find("libcamera:0: no camera 0; libcamera sees no camera"), std::string::npos);
}

// ---- formats ----------------------------------------------------------------------------

TEST(LibcameraFormats, NamesMapToPipelineLayouts) {
    EXPECT_EQ(pixelFormatFromName("YUYV"), PixelFormat::Yuyv);
    EXPECT_EQ(pixelFormatFromName("NV12"), PixelFormat::Nv12);
    EXPECT_EQ(pixelFormatFromName("YUV420"), PixelFormat::Yuv420p);
    EXPECT_EQ(pixelFormatFromName("YUV422"), PixelFormat::Yuv422p);
    EXPECT_FALSE(pixelFormatFromName("NV21"));
    EXPECT_FALSE(pixelFormatFromName("MJPEG"));
    EXPECT_FALSE(pixelFormatFromName("RGB888"));  // read by conversion, not as a layout
    EXPECT_TRUE(isRgbFormat("RGB888"));
    EXPECT_TRUE(isRgbFormat("BGR888"));
    EXPECT_FALSE(isRgbFormat("XRGB8888"));
}

TEST(LibcameraFormats, PreferenceOrder) {
    EXPECT_EQ(preferredFormats({"NV12", "YUYV", "MJPEG"}),
              (std::vector<std::string>{"YUYV", "NV12"}));
    EXPECT_EQ(preferredFormats({"YUV422", "YUV420", "NV21", "SRGGB10_CSI2P"}),
              (std::vector<std::string>{"YUV420", "YUV422"}));
    // vimc: RGB only, converted.
    EXPECT_EQ(preferredFormats({"BGR888", "RGB888"}),
              (std::vector<std::string>{"RGB888", "BGR888"}));
    EXPECT_EQ(preferredFormats({"RGB888", "NV12"}), (std::vector<std::string>{"NV12", "RGB888"}));
    EXPECT_TRUE(preferredFormats({"MJPEG", "SBGGR10", "XRGB8888"}).empty());
    EXPECT_TRUE(preferredFormats({}).empty());
}

TEST(LibcameraFormats, PlaneLayouts) {
    PlaneLayout p = planeLayout(PixelFormat::Yuyv, 640, 480, 1280);
    EXPECT_EQ(p.count, 1);
    EXPECT_EQ(p.stride[0], 1280);
    EXPECT_EQ(p.bytes[0], 1280U * 480U);

    p = planeLayout(PixelFormat::Nv12, 640, 481, 704);  // padded stride, odd height
    EXPECT_EQ(p.count, 2);
    EXPECT_EQ(p.stride[1], 704);
    EXPECT_EQ(p.offset[1], 704U * 481U);
    EXPECT_EQ(p.bytes[1], 704U * 241U);

    p = planeLayout(PixelFormat::Yuv420p, 640, 480, 640);
    EXPECT_EQ(p.count, 3);
    EXPECT_EQ(p.stride[1], 320);
    EXPECT_EQ(p.stride[2], 320);
    EXPECT_EQ(p.offset[1], 640U * 480U);
    EXPECT_EQ(p.offset[2], 640U * 480U + 320U * 240U);
    EXPECT_EQ(p.offset[2] + p.bytes[2], frameBytes(PixelFormat::Yuv420p, 640, 480));

    p = planeLayout(PixelFormat::Yuv422p, 640, 480, 640);
    EXPECT_EQ(p.count, 3);
    EXPECT_EQ(p.bytes[1], 320U * 480U);
    EXPECT_EQ(p.offset[2] + p.bytes[2], frameBytes(PixelFormat::Yuv422p, 640, 480));
}

// ---- controls ---------------------------------------------------------------------------

std::vector<ControlDesc> someControls() {
    ControlDesc exposure{"ExposureTime", "int32", false, 1.0, 66666.0, 10000.0, {}};
    ControlDesc gain{"AnalogueGain", "float", false, 1.0, 16.0, 1.0, {}};
    ControlDesc ae{"AeEnable", "bool", false, 0.0, 1.0, 1.0, {0.0, 1.0}};
    ControlDesc mode{"AeExposureMode", "int32", false, 0.0, 3.0, 0.0, {0.0, 1.0, 3.0}};
    ControlDesc gains{"ColourGains", "float", true, 0.0, 32.0, std::nullopt, {}};
    ControlDesc limits{"FrameDurationLimits", "int64", true, 33333.0, 1e6, std::nullopt, {}};
    ControlDesc crop{"ScalerCrop", "rectangle",  false, std::nullopt,
                     std::nullopt, std::nullopt, {}};
    ControlDesc fixed{"Brightness", "float", false, 0.0, 0.0, 0.0, {}};
    ControlDesc inverted{"Contrast", "float", false, 1.0, 0.0, 0.0, {}};  // range left unset
    return {exposure, gain, ae, mode, gains, limits, crop, fixed, inverted};
}

TEST(LibcameraControls, FoundCaseInsensitively) {
    const auto controls = someControls();
    ASSERT_NE(findControl(controls, "exposuretime"), nullptr);
    EXPECT_EQ(findControl(controls, "exposuretime")->name, "ExposureTime");
    EXPECT_EQ(findControl(controls, "AEENABLE")->name, "AeEnable");
    EXPECT_EQ(findControl(controls, "AeEnable")->name, "AeEnable");
    EXPECT_EQ(findControl(controls, "Exposure"), nullptr);  // whole names only
    EXPECT_EQ(findControl(controls, "exposure_time"), nullptr);
    EXPECT_EQ(findControl({}, "AeEnable"), nullptr);
}

TEST(LibcameraControls, ValuesAreTypeRangeAndListChecked) {
    const auto c = someControls();
    EXPECT_FALSE(checkControlValue(c[0], 10000));
    EXPECT_FALSE(checkControlValue(c[0], 66666));
    auto why = checkControlValue(c[0], 70000);
    ASSERT_TRUE(why);
    EXPECT_EQ(*why, "ExposureTime = 70000 is out of range 1..66666");
    why = checkControlValue(c[0], 1LL << 40);
    ASSERT_TRUE(why);
    EXPECT_NE(why->find("a int32 takes"), std::string::npos) << *why;
    EXPECT_FALSE(checkControlValue(c[1], 4));  // floats take whole numbers from the config
    EXPECT_TRUE(checkControlValue(c[1], 0));
    EXPECT_FALSE(checkControlValue(c[2], 0));
    EXPECT_FALSE(checkControlValue(c[2], 1));
    EXPECT_TRUE(checkControlValue(c[2], 2));
    EXPECT_FALSE(checkControlValue(c[3], 3));
    why = checkControlValue(c[3], 2);
    ASSERT_TRUE(why);
    EXPECT_EQ(*why, "AeExposureMode = 2 is not one of the values it takes: 0, 1, 3");
    why = checkControlValue(c[4], 1);
    ASSERT_TRUE(why);
    EXPECT_NE(why->find("several values"), std::string::npos);
    why = checkControlValue(c[5], 33333);
    ASSERT_TRUE(why);
    EXPECT_EQ(*why, "FrameDurationLimits is set from camera.fps");
    why = checkControlValue(c[6], 0);
    ASSERT_TRUE(why);
    EXPECT_EQ(*why, "ScalerCrop is a rectangle control; [camera.controls] sets numbers only");
    EXPECT_FALSE(checkControlValue(c[7], 0));  // min == max: that value only
    EXPECT_TRUE(checkControlValue(c[7], 1));
    EXPECT_FALSE(checkControlValue(c[8], 7));  // min > max: only the type's limits
    ControlDesc byte{"Byte", "byte", false, std::nullopt, std::nullopt, std::nullopt, {}};
    EXPECT_FALSE(checkControlValue(byte, 255));
    EXPECT_TRUE(checkControlValue(byte, 256));
    EXPECT_TRUE(checkControlValue(byte, -1));
}

TEST(LibcameraControls, UnknownNameListsTheCameraControls) {
    const auto controls = someControls();
    const std::string m = unknownControlMessage("Exposure", controls, "/base/cam", 14);
    EXPECT_EQ(m.rfind("[camera.controls] line 14: libcamera camera /base/cam has no control "
                      "\"Exposure\"; its controls are: ExposureTime, AnalogueGain, AeEnable",
                      0),
              0U)
        << m;
    EXPECT_EQ(unknownControlMessage("X", {}, "/base/cam", 0),
              "[camera.controls]: libcamera camera /base/cam has no control \"X\"; it has no "
              "controls");
}

TEST(LibcameraControls, FrameDurations) {
    EXPECT_EQ(frameDurationUs(30.0, 0, 0), 33333);
    EXPECT_EQ(frameDurationUs(29.97, 0, 0), 33367);
    EXPECT_EQ(frameDurationUs(120.0, 16666, 1000000), 16666);  // the camera's fastest
    EXPECT_EQ(frameDurationUs(0.5, 16666, 1000000), 1000000);  // and slowest
    EXPECT_EQ(frameDurationUs(0.0, 16666, 1000000), 0);
}

// ---- the factory --------------------------------------------------------------------------

TEST(LibcameraFactory, MakesTheBackendOrRejectsTheSpec) {
    CameraConfig c;
    c.source = "libcamera:0";
    auto cam = makeCamera(c, nullptr);
    ASSERT_TRUE(cam);
    EXPECT_EQ(cam->info().backend, "libcamera");
    EXPECT_EQ(cam->state(), CameraState::Absent);
    EXPECT_EQ(cam->fd(), -1);
    for (const char* bad : {"libcamera:", "libcamera: 1"}) {
        c.source = bad;
        EXPECT_THROW(makeCamera(c, nullptr), Error) << bad;
    }
    c.source = "libcamera:0";
    c.pixel_format = "MJPG";  // a v4l2: setting
    EXPECT_THROW(makeCamera(c, nullptr), Error);
}

// ---- the real library ---------------------------------------------------------------------

std::int64_t monotonicNs() {
    timespec ts{};
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000LL + ts.tv_nsec;
}

TEST(LibcameraReal, ListingWorksWithOrWithoutCameras) {
    std::string error = "stale";
    const auto cameras = listLibcameraCameras(error);
    // Debian's libcamera starts its CameraManager without any media device (no error, empty).
    EXPECT_EQ(error, "");
    for (const auto& cam : cameras) {
        EXPECT_FALSE(cam.id.empty());
        EXPECT_FALSE(cam.formats.empty()) << cam.id;
    }
}

// A camera index past the end: NoDevice naming what is there, fast, nothing left open, and
// the shared CameraManager comes and goes every time.
TEST(LibcameraReal, MissingCameraIsNoDeviceRepeatedly) {
    std::string error;
    const auto present = listLibcameraCameras(error);
    ASSERT_EQ(error, "");
    CameraConfig c;
    c.source = "libcamera:" + std::to_string(present.size());
    auto cam = makeCamera(c, nullptr);
    for (int i = 0; i < 3; ++i) {
        const auto t0 = std::chrono::steady_clock::now();
        const CameraResult r = cam->open();
        const auto took = std::chrono::steady_clock::now() - t0;
        ASSERT_FALSE(r);
        EXPECT_EQ(r.error->kind, CameraErrorKind::NoDevice);
        EXPECT_NE(r.error->message.find(c.source + ": no camera"), std::string::npos)
            << r.error->message;
        if (present.empty()) {
            EXPECT_NE(r.error->message.find("libcamera sees no camera"), std::string::npos);
        } else {
            EXPECT_NE(r.error->message.find(present[0].id), std::string::npos);
        }
        EXPECT_LT(took, std::chrono::seconds(5));
        EXPECT_EQ(cam->state(), CameraState::Absent);
        EXPECT_EQ(cam->fd(), -1);
        ASSERT_TRUE(cam->lastError());
        EXPECT_EQ(cam->lastError()->kind, CameraErrorKind::NoDevice);
        FrameRef ref;
        EXPECT_EQ(cam->read(ref), ReadResult::WouldBlock);
        EXPECT_FALSE(cam->start());  // wrong state
        cam->stop();
        cam->close();
    }
    // By id, and with fresh camera objects (a CameraManager per open, never two at once).
    c.source = "libcamera:/base/platform/facebox-nonexistent";
    for (int i = 0; i < 3; ++i) {
        auto other = makeCamera(c, nullptr);
        const CameraResult r = other->open();
        ASSERT_FALSE(r);
        EXPECT_EQ(r.error->kind, CameraErrorKind::NoDevice);
        EXPECT_NE(r.error->message.find("no libcamera camera with id"), std::string::npos);
    }
}

// Streaming on the first camera libcamera lists (vimc in the VM harness).
class LibcameraLive : public ::testing::Test {
  protected:
    void SetUp() override {
        std::string error;
        cameras_ = listLibcameraCameras(error);
        if (cameras_.empty()) GTEST_SKIP() << "no libcamera camera (" << error << ")";
    }
    // The first of a few common sizes the camera takes (vimc before Linux 5.16 wants
    // multiples of 6); ASSERTs that one opened.
    std::unique_ptr<Camera> openFirst(CameraConfig c) {
        c.source = "libcamera:0";
        std::string tried;
        for (const auto& [w, h] : {std::pair{640, 480}, {1920, 1080}, {1280, 720}, {960, 540}}) {
            c.width = w;
            c.height = h;
            auto cam = makeCamera(c, nullptr);
            const CameraResult r = cam->open();
            if (r) return cam;
            tried += describe(*r.error) + "\n";
            if (r.error->kind != CameraErrorKind::BadFormat) break;
        }
        ADD_FAILURE() << "could not open libcamera:0:\n" << tried;
        return nullptr;
    }
    static ReadResult waitFrame(Camera& cam, FrameRef& out, int timeout_ms = 3000) {
        const auto deadline =
            std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
        while (std::chrono::steady_clock::now() < deadline) {
            pollfd p{cam.fd(), POLLIN, 0};
            ::poll(&p, 1, 100);
            const ReadResult r = cam.read(out);
            if (r != ReadResult::WouldBlock) return r;
        }
        return ReadResult::WouldBlock;
    }
    std::vector<LibcameraCameraInfo> cameras_;
};

TEST_F(LibcameraLive, StreamsFramesWithMonotonicTimestamps) {
    auto cam = openFirst(CameraConfig{});
    ASSERT_TRUE(cam);
    const CameraInfo& info = cam->info();
    EXPECT_EQ(info.backend, "libcamera");
    EXPECT_EQ(info.device, cameras_[0].id);
    EXPECT_EQ(info.timestamps, "monotonic");
    EXPECT_FALSE(info.pixel_format.empty());
    EXPECT_EQ(cam->fd(), -1);
    ASSERT_TRUE(cam->start()) << describe(*cam->lastError());
    ASSERT_GE(cam->fd(), 0);
    std::int64_t last_ts = 0;
    std::uint64_t last_seq = 0;
    int got = 0;
    for (int i = 0; i < 40 && got < 5; ++i) {
        FrameRef ref;
        const ReadResult r = waitFrame(*cam, ref);
        ASSERT_NE(r, ReadResult::Lost) << describe(*cam->lastError());
        ASSERT_NE(r, ReadResult::WouldBlock) << "no frame within 3 s";
        if (r != ReadResult::Ok) continue;
        const FrameView& v = ref.view();
        EXPECT_EQ(v.width, info.width);
        EXPECT_EQ(v.height, info.height);
        ASSERT_NE(v.plane[0], nullptr);
        volatile std::uint8_t touch = v.plane[0][static_cast<std::ptrdiff_t>(v.stride[0]) *
                                                 (v.height - 1)];  // the mapping is real
        (void)touch;
        EXPECT_GT(v.timestamp_ns, last_ts);
        EXPECT_LT(std::llabs(monotonicNs() - v.timestamp_ns), 5'000'000'000LL);
        if (got > 0) {
            EXPECT_GT(v.sequence, last_seq);
        }
        last_ts = v.timestamp_ns;
        last_seq = v.sequence;
        ++got;
    }
    EXPECT_EQ(got, 5);
    EXPECT_EQ(cam->counters().frames, 5U);
    cam->stop();
    EXPECT_EQ(cam->fd(), -1);
    // stop/start on the same configuration, then a FrameRef that outlives close().
    ASSERT_TRUE(cam->start()) << describe(*cam->lastError());
    FrameRef kept;
    ASSERT_EQ(waitFrame(*cam, kept), ReadResult::Ok);
    cam->close();
    EXPECT_EQ(cam->state(), CameraState::Absent);
    ASSERT_TRUE(kept);
    volatile std::uint8_t touch = kept.view().plane[0][0];
    (void)touch;
    kept.reset();  // after close: a no-op hand-back
    // Reopen: a new CameraManager, the same camera.
    ASSERT_TRUE(cam->open()) << describe(*cam->lastError());
    ASSERT_TRUE(cam->start());
    FrameRef again;
    EXPECT_EQ(waitFrame(*cam, again), ReadResult::Ok);
}

TEST_F(LibcameraLive, HeldFramesDoNotStallTheStream) {
    auto cam = openFirst(CameraConfig{});
    ASSERT_TRUE(cam);
    ASSERT_TRUE(cam->start());
    FrameRef a;
    FrameRef b;
    ASSERT_EQ(waitFrame(*cam, a), ReadResult::Ok);
    ASSERT_EQ(waitFrame(*cam, b), ReadResult::Ok);  // two held, as camera.hpp allows
    for (int i = 0; i < 5; ++i) {
        FrameRef c;
        ASSERT_EQ(waitFrame(*cam, c), ReadResult::Ok) << i;
    }
    EXPECT_GT(b.view().sequence, a.view().sequence);
}

TEST_F(LibcameraLive, UnknownControlIsBadControlListingTheCameraControls) {
    CameraConfig c;
    c.controls = {{"NoSuchControl", 1}};
    c.controls_line = 9;
    c.source = "libcamera:0";
    auto cam = makeCamera(c, nullptr);
    // Size problems would hide the control check: use the size that opens.
    auto probe = openFirst(CameraConfig{});
    ASSERT_TRUE(probe);
    c.width = probe->info().width;
    c.height = probe->info().height;
    probe->close();
    cam = makeCamera(c, nullptr);
    const CameraResult r = cam->open();
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error->kind, CameraErrorKind::BadControl);
    EXPECT_NE(r.error->message.find("[camera.controls] line 9: libcamera camera"),
              std::string::npos)
        << r.error->message;
    EXPECT_EQ(cam->state(), CameraState::Absent);
    // Nothing was left acquired: the camera opens again.
    c.controls.clear();
    cam = makeCamera(c, nullptr);
    EXPECT_TRUE(cam->open()) << describe(*cam->lastError());
}

}  // namespace
}  // namespace facebox
