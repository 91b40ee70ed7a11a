// USB around the cameras: the USB device behind a V4L2 node from a fake sysfs tree (UVC camera,
// vivid, missing attributes) and in the V4L2 backend's CameraInfo; the reset policy; libusb
// hotplug and reset as far as this machine allows (no USB here: start fails soft or stops
// promptly, a reset of a device that is not there says why); the camera manager's timeout
// hook, called between close and reopen.
#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <thread>

#include "hal/camera_manager.hpp"
#include "../support/test_camera.hpp"
#include "hal/usb_camera.hpp"
#include "hal/v4l2_camera.hpp"
#include "tests/support/fake_v4l2.hpp"

namespace facebox {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

// /sys as Linux lays it out: video0/video1 on a UVC camera's interface 1-1.2:1.0 behind a hub
// (the USB device directory 1-1.2 holds idVendor, busnum, ...), video4 on vivid.
class UsbSysfs : public ::testing::Test {
  protected:
    void SetUp() override {
        root_ = fs::temp_directory_path() / ("facebox_usb_sysfs_" + std::to_string(::getpid()));
        fs::remove_all(root_);
        fs::create_directories(root_ / "class" / "video4linux");
        const fs::path usb1 = root_ / "devices" / "pci0000:00" / "0000:00:14.0" / "usb1";
        fs::create_directories(usb1);
        write(usb1 / "idVendor", "1d6b");  // the root hub: must not be mistaken for the camera
        write(usb1 / "idProduct", "0002");
        const fs::path hub = usb1 / "1-1";
        fs::create_directories(hub);
        write(hub / "idVendor", "05e3");
        write(hub / "idProduct", "0610");
        camera_ = hub / "1-1.2";
        fs::create_directories(camera_);
        write(camera_ / "idVendor", "046d");
        write(camera_ / "idProduct", "0825");
        write(camera_ / "manufacturer", "Logitech");
        write(camera_ / "product", "C270 HD WEBCAM");
        write(camera_ / "serial", "2F7A1B30");
        write(camera_ / "speed", "480");
        write(camera_ / "busnum", "1");
        write(camera_ / "devnum", "7");
        const fs::path interface = camera_ / "1-1.2:1.0";
        addNode(interface, 0);
        addNode(interface, 1);
        addNode(root_ / "devices" / "platform" / "vivid.0", 4);
    }
    void TearDown() override { fs::remove_all(root_); }

    static void write(const fs::path& p, const std::string& text) {
        std::ofstream(p) << text << "\n";
    }

    void addNode(const fs::path& device_dir, int n) {
        const std::string name = "video" + std::to_string(n);
        const fs::path node = device_dir / "video4linux" / name;
        fs::create_directories(node);
        fs::create_directory_symlink(fs::relative(device_dir, node), node / "device");
        fs::create_directory_symlink(fs::relative(node, root_ / "class" / "video4linux"),
                                     root_ / "class" / "video4linux" / name);
    }

    fs::path root_;
    fs::path camera_;
};

TEST_F(UsbSysfs, UvcNodeLeadsToTheUsbDevice) {
    const auto info = usbInfoForVideoNode("/dev/video0", root_.string());
    ASSERT_TRUE(info);
    EXPECT_EQ(info->vendor_id, 0x046d);
    EXPECT_EQ(info->product_id, 0x0825);
    EXPECT_EQ(info->manufacturer, "Logitech");
    EXPECT_EQ(info->product, "C270 HD WEBCAM");
    EXPECT_EQ(info->serial, "2F7A1B30");
    EXPECT_EQ(info->speed, "480 Mbit/s (high)");
    EXPECT_EQ(info->bus, 1);
    EXPECT_EQ(info->address, 7);
    EXPECT_EQ(info->port_path, "1-1.2");
    // The metadata node is on the same camera.
    const auto meta = usbInfoForVideoNode("/dev/video1", root_.string());
    ASSERT_TRUE(meta);
    EXPECT_EQ(meta->serial, "2F7A1B30");
}

TEST_F(UsbSysfs, NonUsbAndUnknownNodesHaveNoUsbInfo) {
    EXPECT_FALSE(usbInfoForVideoNode("/dev/video4", root_.string()));  // vivid
    EXPECT_FALSE(usbInfoForVideoNode("/dev/video9", root_.string()));  // no such node
    EXPECT_FALSE(usbInfoForVideoNode("/dev/video0", (root_ / "nowhere").string()));
}

TEST_F(UsbSysfs, MissingAttributesAreEmptyNotFatal) {
    // Cheap cameras have no serial; a kernel may not say the speed or the numbers.
    for (const char* f : {"serial", "manufacturer", "speed", "busnum", "devnum"}) {
        fs::remove(camera_ / f);
    }
    const auto info = usbInfoForVideoNode("/dev/video0", root_.string());
    ASSERT_TRUE(info);
    EXPECT_EQ(info->product, "C270 HD WEBCAM");
    EXPECT_EQ(info->serial, "");
    EXPECT_EQ(info->manufacturer, "");
    EXPECT_EQ(info->speed, "");
    EXPECT_EQ(info->bus, 0);
    EXPECT_EQ(info->address, 0);
    // A garbled id is no answer, rather than the hub's id from the directory above.
    write(camera_ / "idVendor", "zzzz");
    EXPECT_FALSE(usbInfoForVideoNode("/dev/video0", root_.string()));
}

TEST_F(UsbSysfs, V4l2OpenFillsUsbInfoAndDescription) {
    auto fake = std::make_shared<testing::FakeV4l2>();
    fake->path = "/dev/video0";
    V4l2Settings s;
    s.source = "v4l2:/dev/video0";
    s.width = 640;
    s.height = 480;
    s.sys = fake;
    s.sysfs_root = root_.string();
    V4l2Camera cam(s);
    ASSERT_TRUE(cam.open()) << describe(*cam.lastError());
    ASSERT_TRUE(cam.info().usb);
    EXPECT_EQ(cam.info().usb->serial, "2F7A1B30");
    EXPECT_NE(cam.info().description.find("USB 046d:0825 at 480 Mbit/s (high)"), std::string::npos)
        << cam.info().description;
    cam.close();
    fake->path = "/dev/video4";  // vivid
    s.source = "v4l2:/dev/video4";
    V4l2Camera vivid(s);
    ASSERT_TRUE(vivid.open()) << describe(*vivid.lastError());
    EXPECT_FALSE(vivid.info().usb);
    EXPECT_EQ(vivid.info().description.find("USB"), std::string::npos);
}

TEST(UsbSpeed, SysfsMbitNamed) {
    EXPECT_EQ(usbSpeedText("1.5"), "1.5 Mbit/s (low)");
    EXPECT_EQ(usbSpeedText("12"), "12 Mbit/s (full)");
    EXPECT_EQ(usbSpeedText("5000"), "5000 Mbit/s (super)");
    EXPECT_EQ(usbSpeedText("10000"), "10000 Mbit/s (super+)");
    EXPECT_EQ(usbSpeedText("40000"), "40000 Mbit/s");
    EXPECT_EQ(usbSpeedText(""), "");
}

constexpr std::int64_t kSec = 1'000'000'000LL;

TEST(UsbResetPolicyTest, ResetsAfterRepeatedTimeouts) {
    UsbResetPolicy p;  // 2 timeouts, once a minute
    EXPECT_FALSE(p.onTimeout(10 * kSec));
    EXPECT_EQ(p.consecutiveTimeouts(), 1);
    EXPECT_TRUE(p.onTimeout(13 * kSec));
    EXPECT_EQ(p.consecutiveTimeouts(), 0);  // the count starts over after a reset
    EXPECT_FALSE(p.onTimeout(16 * kSec));
}

TEST(UsbResetPolicyTest, AtMostOncePerMinute) {
    UsbResetPolicy p(2, 60 * kSec);
    EXPECT_FALSE(p.onTimeout(0));
    EXPECT_TRUE(p.onTimeout(3 * kSec));
    for (std::int64_t t = 6; t < 63; t += 3) EXPECT_FALSE(p.onTimeout(t * kSec)) << t;
    EXPECT_TRUE(p.onTimeout(63 * kSec));  // a minute after the first reset
    EXPECT_FALSE(p.onTimeout(66 * kSec));
}

TEST(UsbResetPolicyTest, FramesInBetweenResetTheCount) {
    UsbResetPolicy p(3, 60 * kSec);
    EXPECT_FALSE(p.onTimeout(0));
    EXPECT_FALSE(p.onTimeout(3 * kSec));
    p.onFrames();  // it came back: those timeouts were not "repeated"
    EXPECT_EQ(p.consecutiveTimeouts(), 0);
    EXPECT_FALSE(p.onTimeout(6 * kSec));
    EXPECT_FALSE(p.onTimeout(9 * kSec));
    EXPECT_TRUE(p.onTimeout(12 * kSec));
}

TEST(UsbHotplugTest, StartsAndStopsPromptlyOrFailsSoft) {
    std::string warning;
    const auto t0 = Clock::now();
    auto hotplug = UsbHotplug::start(
        std::nullopt, [](const UsbEvent&) {}, warning);
    if (!hotplug) {
        // No usbfs or no hotplug here: the daemon falls back to polling and says so.
        EXPECT_FALSE(warning.empty());
        EXPECT_NE(warning.find("every second"), std::string::npos) << warning;
        return;
    }
    EXPECT_TRUE(warning.empty()) << warning;
    std::this_thread::sleep_for(std::chrono::milliseconds(150));  // the thread is in libusb
    const auto t1 = Clock::now();
    hotplug.reset();
    EXPECT_LT(Clock::now() - t1, std::chrono::milliseconds(200));
    EXPECT_LT(Clock::now() - t0, std::chrono::seconds(2));
    // With a vid:pid filter too.
    hotplug = UsbHotplug::start(
        std::pair<std::uint16_t, std::uint16_t>{0x046d, 0x0825}, [](const UsbEvent&) {}, warning);
    ASSERT_TRUE(hotplug) << warning;
    const auto t2 = Clock::now();
    hotplug.reset();
    EXPECT_LT(Clock::now() - t2, std::chrono::milliseconds(200));
}

TEST(UsbReset, AbsentDeviceIsAClearError) {
    UsbDeviceInfo dev;
    dev.vendor_id = 0x046d;
    dev.product_id = 0x0825;
    dev.bus = 250;
    dev.address = 99;
    std::string error;
    EXPECT_FALSE(resetUsbDevice(dev, error));
    // Either libusb cannot start here at all, or there is no such device.
    const bool no_libusb = error.find("libusb cannot start") != std::string::npos;
    const bool no_device = error.find("no USB device at bus 250, address 99") != std::string::npos;
    EXPECT_TRUE(no_libusb || no_device) << error;
}

TEST(UsbList, ListsOrSaysWhyNot) {
    std::string error;
    const std::vector<UsbDeviceInfo> devices = listUsbVideoDevices(error);
    if (!error.empty()) {
        EXPECT_TRUE(devices.empty());
        return;
    }
    for (const UsbDeviceInfo& d : devices) {
        EXPECT_GT(d.bus, 0);
        EXPECT_FALSE(d.port_path.empty());
    }
}

// The manager calls on_timeout once per frame timeout, with the camera already closed and
// before it opens it again.
TEST(CameraManagerHook, OnTimeoutBetweenCloseAndReopen) {
    std::int64_t now = 5 * kSec;
    TestCamera* cam = nullptr;
    struct Call {
        CameraState camera_state;
        int opens;
        CameraErrorKind kind;
        std::uint64_t timeouts;
    };
    std::vector<Call> calls;
    CameraManagerOptions o;
    o.clock = [&now] { return now; };
    o.on_timeout = [&](const CameraStatus& s) {
        calls.push_back({cam->state(), cam->opens(), s.error ? s.error->kind : CameraErrorKind::Io,
                         s.timeouts});
    };
    CameraManager mgr(
        [&cam] {
            auto c = std::make_unique<TestCamera>();
            cam = c.get();
            return c;
        },
        o);
    const auto advanceMs = [&now](int ms) { now += static_cast<std::int64_t>(ms) * 1'000'000; };
    mgr.tick();
    ASSERT_EQ(mgr.state(), CameraState::Streaming);
    cam->freeze(true);
    advanceMs(2000);
    mgr.tick();
    ASSERT_EQ(mgr.state(), CameraState::Lost);
    ASSERT_EQ(calls.size(), 1U);
    EXPECT_EQ(calls[0].camera_state, CameraState::Absent);  // closed first
    EXPECT_EQ(calls[0].opens, 1);                           // not reopened yet
    EXPECT_EQ(calls[0].kind, CameraErrorKind::Timeout);
    EXPECT_EQ(calls[0].timeouts, 1U);
    for (int i = 0; i < 5; ++i) {
        advanceMs(100);
        mgr.tick();  // waiting for the retry: no more calls
    }
    EXPECT_EQ(calls.size(), 1U);
    advanceMs(500);
    mgr.tick();
    ASSERT_EQ(mgr.state(), CameraState::Streaming);  // reopened, the hook not called again
    EXPECT_EQ(cam->opens(), 2);
    EXPECT_EQ(calls.size(), 1U);
    advanceMs(2000);  // still frozen: a second timeout, a second call
    mgr.tick();
    ASSERT_EQ(calls.size(), 2U);
    EXPECT_EQ(calls[1].opens, 2);
    EXPECT_EQ(calls[1].timeouts, 2U);
    // A loss that is not a timeout (unplug) does not call it.
    cam->freeze(false);
    advanceMs(1000);
    mgr.tick();
    ASSERT_EQ(mgr.state(), CameraState::Streaming);
    cam->unplug();
    FrameRef ref;
    EXPECT_EQ(mgr.read(ref), ReadResult::Lost);
    EXPECT_EQ(calls.size(), 2U);
}

}  // namespace
}  // namespace facebox
