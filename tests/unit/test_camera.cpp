// Camera layer, pure logic: V4L2 control-name mapping (v4l2-ctl's name2var), format checks
// and their error texts from fake enumerations, source strings, usb:VID:PID resolution over a
// fake sysfs tree, timestamps, errno classification.
//
// No V4L2 device exists on the build machines (no /dev/video*, no loadable modules): the real
// backend's ioctl paths run here against a fake device (test_camera_v4l2.cpp) and against the
// kernel's vivid and v4l2loopback drivers in the VM harness (issue 6, tests/vm/). Tests that
// need a real /dev/video* GTEST_SKIP when there is none.
#include <gtest/gtest.h>
#include <linux/videodev2.h>
#include <unistd.h>

#include <cerrno>
#include <filesystem>
#include <fstream>

#include "hal/camera.hpp"
#include "hal/v4l2_logic.hpp"
#include "pipeline/error.hpp"

namespace facebox {
namespace {

namespace fs = std::filesystem;
using namespace facebox::v4l2;

TEST(ControlNames, MatchV4l2Ctl) {
    // Old uvcvideo names (before Linux 5.16) and the V4L2 core's current ones.
    EXPECT_EQ(controlVarName("White Balance Temperature, Auto"), "white_balance_temperature_auto");
    EXPECT_EQ(controlVarName("Exposure (Absolute)"), "exposure_absolute");
    EXPECT_EQ(controlVarName("Power Line Frequency"), "power_line_frequency");
    EXPECT_EQ(controlVarName("White Balance, Automatic"), "white_balance_automatic");
    EXPECT_EQ(controlVarName("Exposure Time, Absolute"), "exposure_time_absolute");
    EXPECT_EQ(controlVarName("Focus, Automatic Continuous"), "focus_automatic_continuous");
    EXPECT_EQ(controlVarName("Brightness"), "brightness");
    EXPECT_EQ(controlVarName("Auto Exposure"), "auto_exposure");
}

TEST(ControlNames, CollapsesRunsAndTrims) {
    EXPECT_EQ(controlVarName("  Gain -- (dB)  "), "gain_db");
    EXPECT_EQ(controlVarName("(x)"), "x");
    EXPECT_EQ(controlVarName("A/B"), "a_b");
    EXPECT_EQ(controlVarName("Red Balance 2"), "red_balance_2");
    EXPECT_EQ(controlVarName("4:2:2 Mode"), "4_2_2_mode");
    EXPECT_EQ(controlVarName("---"), "");
    EXPECT_EQ(controlVarName(""), "");
    // Bytes outside ASCII are separators, as isalnum() in the C locale says.
    EXPECT_EQ(controlVarName("Gr\xC3\xBC"
                             "n"),
              "gr_n");
}

TEST(ControlNames, AliasesCoverTheUvcRename) {
    EXPECT_EQ(controlAlias("exposure_absolute"), "exposure_time_absolute");
    EXPECT_EQ(controlAlias("exposure_time_absolute"), "exposure_absolute");
    EXPECT_EQ(controlAlias("white_balance_temperature_auto"), "white_balance_automatic");
    EXPECT_EQ(controlAlias("exposure_auto"), "auto_exposure");
    EXPECT_EQ(controlAlias("brightness"), "");
}

ControlDesc control(const std::string& label, std::uint32_t type, std::int64_t lo, std::int64_t hi,
                    std::uint64_t step = 1) {
    ControlDesc c;
    c.label = label;
    c.name = controlVarName(label);
    c.type = type;
    c.minimum = lo;
    c.maximum = hi;
    c.step = step;
    return c;
}

std::vector<ControlDesc> webcamControls() {
    std::vector<ControlDesc> cs;
    cs.push_back(control("Brightness", V4L2_CTRL_TYPE_INTEGER, -64, 64));
    cs.push_back(control("White Balance, Automatic", V4L2_CTRL_TYPE_BOOLEAN, 0, 1));
    ControlDesc plf = control("Power Line Frequency", V4L2_CTRL_TYPE_MENU, 0, 2);
    plf.menu = {{0, "Disabled"}, {1, "50 Hz"}, {2, "60 Hz"}};
    cs.push_back(plf);
    ControlDesc ae = control("Auto Exposure", V4L2_CTRL_TYPE_MENU, 0, 3);
    ae.menu = {{1, "Manual Mode"}, {3, "Aperture Priority Mode"}};  // 0 and 2 are holes
    cs.push_back(ae);
    cs.push_back(control("Exposure Time, Absolute", V4L2_CTRL_TYPE_INTEGER, 3, 2047));
    cs.push_back(control("Focus, Absolute", V4L2_CTRL_TYPE_INTEGER, 0, 250, 5));
    return cs;
}

TEST(Controls, FoundByNameOrAlias) {
    const auto cs = webcamControls();
    ASSERT_NE(findControl(cs, "brightness"), nullptr);
    ASSERT_NE(findControl(cs, "exposure_absolute"), nullptr);  // config written for an old kernel
    EXPECT_EQ(findControl(cs, "exposure_absolute")->label, "Exposure Time, Absolute");
    EXPECT_EQ(findControl(cs, "white_balance_temperature_auto")->name, "white_balance_automatic");
    EXPECT_EQ(findControl(cs, "Brightness"), nullptr);  // names are v4l2-ctl's, lower case
    EXPECT_EQ(findControl(cs, "zoom_absolute"), nullptr);
}

TEST(Controls, ValuesAreRangeAndMenuChecked) {
    const auto cs = webcamControls();
    EXPECT_FALSE(checkControlValue(*findControl(cs, "brightness"), -64));
    EXPECT_FALSE(checkControlValue(*findControl(cs, "brightness"), 64));
    auto why = checkControlValue(*findControl(cs, "brightness"), 65);
    ASSERT_TRUE(why);
    EXPECT_EQ(*why, "brightness = 65: out of range -64..64");
    EXPECT_TRUE(checkControlValue(*findControl(cs, "white_balance_automatic"), 2));
    EXPECT_FALSE(checkControlValue(*findControl(cs, "power_line_frequency"), 1));
    why = checkControlValue(*findControl(cs, "auto_exposure"), 2);
    ASSERT_TRUE(why);
    EXPECT_EQ(*why,
              "auto_exposure = 2: not a menu entry; valid: 1 (Manual Mode), "
              "3 (Aperture Priority Mode)");
    EXPECT_FALSE(checkControlValue(*findControl(cs, "focus_absolute"), 25));
    why = checkControlValue(*findControl(cs, "focus_absolute"), 27);
    ASSERT_TRUE(why);
    EXPECT_NE(why->find("step of 5"), std::string::npos) << *why;
}

TEST(Controls, ReadOnlyAndUnsettableTypesAreRefused) {
    ControlDesc ro = control("Exposure Time, Absolute", V4L2_CTRL_TYPE_INTEGER, 3, 2047);
    ro.flags = V4L2_CTRL_FLAG_READ_ONLY;
    EXPECT_NE(checkControlValue(ro, 100)->find("read-only"), std::string::npos);
    const ControlDesc str = control("Serial", V4L2_CTRL_TYPE_STRING, 0, 32);
    EXPECT_NE(checkControlValue(str, 1)->find("str control cannot be set"), std::string::npos);
    ControlDesc inactive = control("Exposure Time, Absolute", V4L2_CTRL_TYPE_INTEGER, 3, 2047);
    inactive.flags = V4L2_CTRL_FLAG_INACTIVE;  // the driver decides once auto is off
    EXPECT_FALSE(checkControlValue(inactive, 100));
}

TEST(Controls, UnknownNameListsTheCameraControls) {
    const std::string msg =
        unknownControlMessage("white_balance_auto", webcamControls(), "/dev/video0", 12);
    EXPECT_EQ(msg,
              "[camera.controls] line 12: /dev/video0 has no control \"white_balance_auto\"; "
              "its controls are: brightness, white_balance_automatic, power_line_frequency, "
              "auto_exposure, exposure_time_absolute, focus_absolute");
    EXPECT_EQ(unknownControlMessage("x", {}, "/dev/video3", 0),
              "[camera.controls]: /dev/video3 has no control \"x\"; it has no controls");
}

TEST(Controls, CameraControlViewShowsMenusAndFlags) {
    auto cs = webcamControls();
    cs[2].flags = V4L2_CTRL_FLAG_INACTIVE;
    const CameraControl c = toCameraControl(cs[2], 1);
    EXPECT_EQ(c.name, "power_line_frequency");
    EXPECT_EQ(c.type, "menu");
    EXPECT_TRUE(c.inactive);
    EXPECT_EQ(c.value, 1);
    ASSERT_EQ(c.menu.size(), 3U);
    EXPECT_EQ(c.menu[1], "1: 50 Hz");
}

std::vector<FormatDesc> yuyvOnly() {
    return {{V4L2_PIX_FMT_YUYV,
             "YUYV 4:2:2",
             {FrameSizeRange::exact(640, 480), FrameSizeRange::exact(1280, 720)}}};
}

std::vector<FormatDesc> uvcOffer() {
    auto offer = yuyvOnly();
    offer.push_back({V4L2_PIX_FMT_MJPEG,
                     "Motion-JPEG",
                     {FrameSizeRange::exact(640, 480), FrameSizeRange::exact(1920, 1080)}});
    return offer;
}

TEST(Formats, FourccNames) {
    EXPECT_EQ(fourccToString(V4L2_PIX_FMT_YUYV), "YUYV");
    EXPECT_EQ(fourccToString(V4L2_PIX_FMT_MJPEG), "MJPG");
    EXPECT_EQ(fourccFromName("YUYV"), V4L2_PIX_FMT_YUYV);
    EXPECT_EQ(fourccFromName("mjpg"), V4L2_PIX_FMT_MJPEG);
    EXPECT_EQ(fourccFromName("MJPEG"), V4L2_PIX_FMT_MJPEG);
    EXPECT_EQ(fourccFromName("NV12"), 0U);
}

TEST(Formats, OfferedFormatPasses) {
    EXPECT_FALSE(checkOffered(uvcOffer(), V4L2_PIX_FMT_YUYV, 1280, 720, "/dev/video0"));
    EXPECT_FALSE(checkOffered(uvcOffer(), V4L2_PIX_FMT_MJPEG, 1920, 1080, "/dev/video0"));
    // A driver that enumerates nothing leaves the decision to S_FMT.
    EXPECT_FALSE(checkOffered({}, V4L2_PIX_FMT_MJPEG, 1920, 1080, "/dev/video0"));
    EXPECT_FALSE(
        checkOffered({{V4L2_PIX_FMT_YUYV, "", {}}}, V4L2_PIX_FMT_YUYV, 8, 8, "/dev/video0"));
}

TEST(Formats, MissingFormatNamesWhatIsOffered) {
    const auto why = checkOffered(yuyvOnly(), V4L2_PIX_FMT_MJPEG, 1280, 720, "/dev/video0");
    ASSERT_TRUE(why);
    EXPECT_EQ(*why, "MJPG requested but /dev/video0 offers only YUYV");
}

TEST(Formats, MissingSizeNamesTheSizes) {
    const auto why = checkOffered(uvcOffer(), V4L2_PIX_FMT_MJPEG, 1280, 720, "/dev/video0");
    ASSERT_TRUE(why);
    EXPECT_EQ(*why, "/dev/video0 offers MJPG at 640x480, 1920x1080, not at 1280x720");
}

TEST(Formats, StepwiseRanges) {
    // vivid-style: any size from 16x16 to 4096x2160 in steps of 2.
    const std::vector<FormatDesc> offer = {{V4L2_PIX_FMT_YUYV, "", {{16, 4096, 2, 16, 2160, 2}}}};
    EXPECT_FALSE(checkOffered(offer, V4L2_PIX_FMT_YUYV, 1280, 720, "/dev/video1"));
    const auto why = checkOffered(offer, V4L2_PIX_FMT_YUYV, 1281, 720, "/dev/video1");
    ASSERT_TRUE(why);
    EXPECT_EQ(*why, "/dev/video1 offers YUYV at 16x16..4096x2160, not at 1281x720");
    EXPECT_EQ(describeOffer(uvcOffer()), "YUYV 640x480, 1280x720; MJPG 640x480, 1920x1080");
    EXPECT_EQ(describeOffer({}), "nothing");
}

TEST(Formats, NegotiationResultIsChecked) {
    const auto offer = uvcOffer();
    EXPECT_FALSE(checkNegotiated(offer, V4L2_PIX_FMT_YUYV, 1280, 720, V4L2_PIX_FMT_YUYV, 1280, 720,
                                 "/dev/video0"));
    auto why = checkNegotiated(offer, V4L2_PIX_FMT_YUYV, 1280, 720, V4L2_PIX_FMT_YUYV, 640, 480,
                               "/dev/video0");
    ASSERT_TRUE(why);
    EXPECT_EQ(*why,
              "asked /dev/video0 for YUYV 1280x720, the driver set YUYV 640x480 (it offers "
              "YUYV 640x480, 1280x720; MJPG 640x480, 1920x1080)");
    // The driver silently fell back to its only format.
    why = checkNegotiated(yuyvOnly(), V4L2_PIX_FMT_MJPEG, 1280, 720, V4L2_PIX_FMT_YUYV, 1280, 720,
                          "/dev/video0");
    ASSERT_TRUE(why);
    EXPECT_EQ(*why, "MJPG requested but /dev/video0 offers only YUYV");
}

TEST(Formats, FrameIntervals) {
    EXPECT_DOUBLE_EQ(fpsFromInterval(1, 30), 30.0);
    EXPECT_DOUBLE_EQ(fpsFromInterval(2, 25), 12.5);  // vivid's webcam input at 720p
    EXPECT_DOUBLE_EQ(fpsFromInterval(0, 30), 0.0);
    EXPECT_EQ(intervalFromFps(30.0), std::make_pair(1U, 30U));
    EXPECT_EQ(intervalFromFps(29.97), std::make_pair(1001U, 30000U));
    EXPECT_EQ(intervalFromFps(12.5), std::make_pair(1000U, 12500U));
    EXPECT_EQ(intervalFromFps(0.0), std::make_pair(0U, 0U));
}

TEST(Sources, V4l2SourceStrings) {
    std::string error;
    auto s = parseV4l2Source("v4l2:/dev/video2", error);
    ASSERT_TRUE(s);
    EXPECT_EQ(s->path, "/dev/video2");
    EXPECT_FALSE(s->usb);
    s = parseV4l2Source("v4l2:video0", error);
    ASSERT_TRUE(s);
    EXPECT_EQ(s->path, "/dev/video0");
    s = parseV4l2Source("v4l2:usb:046d:0825", error);
    ASSERT_TRUE(s && s->usb);
    EXPECT_EQ(s->usb->vendor, 0x046d);
    EXPECT_EQ(s->usb->product, 0x0825);
    EXPECT_EQ(toString(*s->usb), "046d:0825");
    EXPECT_TRUE(parseV4l2Source("v4l2:usb:1BCF:28C4", error));
    for (const char* bad :
         {"v4l2:", "v4l2:usb:046d", "v4l2:usb:046d:xyz", "v4l2:usb:12345:1", "usb:046d:0825"}) {
        EXPECT_FALSE(parseV4l2Source(bad, error)) << bad;
        EXPECT_FALSE(error.empty());
    }
}

TEST(Sources, MakeCameraRejectsMalformedStrings) {
    CameraConfig c;
    c.source = "v4l2:usb:nope";
    EXPECT_THROW(makeCamera(c, nullptr), Error);
    c.source = "v4l2:/dev/video0";
    c.pixel_format = "H264";
    EXPECT_THROW(makeCamera(c, nullptr), Error);
    c.pixel_format = "YUYV";
    EXPECT_EQ(makeCamera(c, nullptr)->info().backend, "v4l2");
    c.source = "demo:";
    EXPECT_THROW(makeCamera(c, nullptr), Error);  // needs a layout
    c.source = "yuyv:take.yuyv";
    EXPECT_THROW(makeCamera(c, nullptr), Error);
    c.source = "";
    EXPECT_THROW(makeCamera(c, nullptr), Error);
    // A missing file is not a config error: it is a camera that is not there (yet).
    c.source = "yuyv:/nonexistent/take.yuyv@8x4";
    auto cam = makeCamera(c, nullptr);
    const CameraResult r = cam->open();
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error->kind, CameraErrorKind::NoDevice);
}

// A sysfs tree as Linux lays it out for two UVC cameras (capture + metadata node each) and a
// vivid device (platform, not USB).
class FakeSysfs : public ::testing::Test {
  protected:
    void SetUp() override {
        root_ = fs::temp_directory_path() / ("facebox_sysfs_" + std::to_string(::getpid()));
        fs::remove_all(root_);
        fs::create_directories(root_ / "class" / "video4linux");
        addUsbCamera("1-1", "046d", "0825", {0, 1});
        addUsbCamera("1-2", "1bcf", "28c4", {2, 3});
        const fs::path vivid = root_ / "devices" / "platform" / "vivid.0";
        addNode(vivid, 4, 0);
    }
    void TearDown() override { fs::remove_all(root_); }

    static void write(const fs::path& p, const std::string& text) {
        std::ofstream(p) << text << "\n";
    }

    void addNode(const fs::path& device_dir, int n, int index) {
        const std::string name = "video" + std::to_string(n);
        const fs::path node = device_dir / "video4linux" / name;
        fs::create_directories(node);
        write(node / "index", std::to_string(index));
        write(node / "name", "camera " + std::to_string(n));
        fs::create_directory_symlink(fs::relative(device_dir, node), node / "device");
        fs::create_directory_symlink(fs::relative(node, root_ / "class" / "video4linux"),
                                     root_ / "class" / "video4linux" / name);
    }

    void addUsbCamera(const std::string& port, const std::string& vid, const std::string& pid,
                      std::initializer_list<int> nodes) {
        const fs::path usb = root_ / "devices" / "pci0000:00" / "0000:00:14.0" / "usb1" / port;
        fs::create_directories(usb);
        write(usb / "idVendor", vid);
        write(usb / "idProduct", pid);
        const fs::path interface = usb / (port + ":1.0");  // uvcvideo binds the interface
        fs::create_directories(interface);
        int index = 0;
        for (int n : nodes) addNode(interface, n, index++);
    }

    fs::path root_;
};

TEST_F(FakeSysfs, ResolvesVidPidToTheCaptureNode) {
    std::string error;
    auto node = findUsbVideoNode(root_, "/dev", {0x046d, 0x0825}, error);
    ASSERT_TRUE(node) << error;
    EXPECT_EQ(*node, "/dev/video0");
    node = findUsbVideoNode(root_, "/dev", {0x1bcf, 0x28c4}, error);
    ASSERT_TRUE(node) << error;
    EXPECT_EQ(*node, "/dev/video2");  // not video3, its metadata node
}

TEST_F(FakeSysfs, MissingCameraSaysWhatIsThere) {
    std::string error;
    EXPECT_FALSE(findUsbVideoNode(root_, "/dev", {0x05a3, 0x9230}, error));
    EXPECT_EQ(error,
              "no USB camera 05a3:9230 is plugged in (V4L2 nodes: video0 (046d:0825), "
              "video2 (1bcf:28c4), video4 (not USB))");
    EXPECT_FALSE(findUsbVideoNode(root_ / "nowhere", "/dev", {0x05a3, 0x9230}, error));
    EXPECT_NE(error.find("no V4L2 devices at all"), std::string::npos) << error;
}

TEST_F(FakeSysfs, UnpluggedCameraDisappears) {
    fs::remove(root_ / "class" / "video4linux" / "video0");
    fs::remove(root_ / "class" / "video4linux" / "video1");
    std::string error;
    EXPECT_FALSE(findUsbVideoNode(root_, "/dev", {0x046d, 0x0825}, error));
}

TEST_F(FakeSysfs, CameraOpenReportsNoDeviceForAnAbsentUsbId) {
    CameraConfig c;
    c.source = "v4l2:usb:05a3:9230";
    CameraOptions o;
    o.sysfs_root = root_.string();
    auto cam = makeCamera(c, nullptr, o);
    const CameraResult r = cam->open();
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error->kind, CameraErrorKind::NoDevice);
    EXPECT_NE(r.error->message.find("05a3:9230"), std::string::npos);
    EXPECT_EQ(cam->state(), CameraState::Absent);
}

TEST(Timestamps, KernelMonotonicStampsAreKept) {
    bool kernel = false;
    EXPECT_EQ(frameTimestampNs(V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC, 12, 345678, 99, kernel),
              12'345'678'000LL);
    EXPECT_TRUE(kernel);
    // v4l2loopback passes through its producer's stamps (COPY): use the dequeue time.
    EXPECT_EQ(frameTimestampNs(V4L2_BUF_FLAG_TIMESTAMP_COPY, 12, 345678, 99, kernel), 99);
    EXPECT_FALSE(kernel);
    EXPECT_EQ(frameTimestampNs(V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC, 0, 0, 77, kernel), 77);
    EXPECT_FALSE(kernel);
}

TEST(Errors, ErrnoClassification) {
    EXPECT_EQ(errnoKind(ENOENT), CameraErrorKind::NoDevice);
    EXPECT_EQ(errnoKind(ENODEV), CameraErrorKind::NoDevice);
    EXPECT_EQ(errnoKind(EBUSY), CameraErrorKind::Busy);
    EXPECT_EQ(errnoKind(EIO), CameraErrorKind::Io);
    EXPECT_TRUE(errnoMeansLost(ENODEV));
    EXPECT_TRUE(errnoMeansLost(EIO));
    EXPECT_FALSE(errnoMeansLost(EAGAIN));
    EXPECT_FALSE(errnoMeansLost(EINTR));
    EXPECT_EQ(describe({CameraErrorKind::Busy, "/dev/video0 is in use"}),
              "busy: /dev/video0 is in use");
    EXPECT_STREQ(toString(CameraState::Lost), "lost");
}

TEST(FrameSlotsTest, SlotsComeBackWhenRefsDie) {
    auto slots = std::make_shared<FrameSlots>(2);
    const int a = slots->acquire();
    const int b = slots->acquire();
    EXPECT_GE(a, 0);
    EXPECT_GE(b, 0);
    EXPECT_EQ(slots->acquire(), -1);
    FrameView v;
    {
        FrameRef ref = slots->makeRef(a, v);
        FrameRef moved = std::move(ref);
        EXPECT_FALSE(ref.valid());  // NOLINT(bugprone-use-after-move): testing the move
        EXPECT_TRUE(moved.valid());
        EXPECT_EQ(slots->acquire(), -1);
    }
    EXPECT_EQ(slots->acquire(), a);
}

TEST(FrameCopy, PlanarLayoutsArePackedTightly) {
    std::vector<std::uint8_t> src(64 * 10, 0);
    for (std::size_t i = 0; i < src.size(); ++i) src[i] = static_cast<std::uint8_t>(i);
    FrameView v;
    v.format = PixelFormat::Yuv420p;
    v.width = 6;
    v.height = 4;
    v.plane[0] = src.data();
    v.plane[1] = src.data() + 64 * 4;
    v.plane[2] = src.data() + 64 * 6;
    v.stride[0] = v.stride[1] = v.stride[2] = 64;
    v.sequence = 9;
    std::vector<std::uint8_t> dst;
    const FrameView c = copyFrame(v, dst);
    EXPECT_EQ(dst.size(), frameBytes(PixelFormat::Yuv420p, 6, 4));
    EXPECT_EQ(c.stride[0], 6);
    EXPECT_EQ(c.stride[1], 3);
    EXPECT_EQ(c.sequence, 9U);
    EXPECT_EQ(c.plane[0][6 + 1], src[64 + 1]);
    EXPECT_EQ(c.plane[1][3 + 2], src[64 * 4 + 64 + 2]);
    EXPECT_EQ(c.plane[2][3], src[64 * 7]);
}

}  // namespace
}  // namespace facebox
