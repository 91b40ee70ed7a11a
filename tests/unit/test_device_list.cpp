// `facebox devices` listing over fake devices: a /dev with several fake V4L2 nodes (a UVC
// camera's capture and metadata nodes, a platform device with a stepwise size and a frame
// rate range, a node the user may not open) and the sysfs tree that ties the UVC ones to
// their USB id. GPIO only as far as a machine without chips allows (gpio-sim: the VM harness).
#include <fcntl.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <memory>

#include "hal/device_list.hpp"
#include "tests/support/fake_v4l2.hpp"
#include "tests/support/run_command.hpp"

namespace facebox {
namespace {

namespace fs = std::filesystem;
using testing::FakeV4l2;

// Several fake nodes behind one V4l2Sys: calls go to the node by path, then by fd.
class FakeNodes final : public V4l2Sys {
  public:
    std::vector<std::shared_ptr<FakeV4l2>> nodes;

    int open(const char* path, int flags) override {
        for (auto& n : nodes) {
            if (n->path == path) return n->open(path, flags);
        }
        errno = ENOENT;
        return -1;
    }
    int close(int fd) override {
        for (auto& n : nodes) {
            if (n->fd == fd) return n->close(fd);
        }
        errno = EBADF;
        return -1;
    }
    int ioctl(int fd, unsigned long request, void* arg) override {
        for (auto& n : nodes) {
            if (n->fd == fd) return n->ioctl(fd, request, arg);
        }
        errno = EBADF;
        return -1;
    }
    void* mmap(std::size_t, int, std::int64_t) override {
        errno = EINVAL;
        return MAP_FAILED;
    }
    int munmap(void*, std::size_t) override { return 0; }
};

class DeviceList : public ::testing::Test {
  protected:
    void SetUp() override {
        fs::create_directories(sys_ / "class" / "video4linux");
        fs::create_directories(dev_);
        const fs::path usb = sys_ / "devices" / "pci0000:00" / "0000:00:14.0" / "usb1" / "1-1";
        fs::create_directories(usb);
        write(usb / "idVendor", "046d");
        write(usb / "idProduct", "0825");
        write(usb / "speed", "480");
        const fs::path platform = sys_ / "devices" / "platform" / "vivid.0";

        auto& cam = add(0, usb / "1-1:1.0", 0);  // uvcvideo binds the interface
        cam.formats = {{V4L2_PIX_FMT_YUYV, {{640, 480}, {1280, 720}}},
                       {V4L2_PIX_FMT_MJPEG, {{1920, 1080}}}};
        cam.size_rates = {{1280, 720, {10.0, 7.5}}};
        add(1, usb / "1-1:1.0", 1).capture = false;  // its metadata node

        auto& vivid = add(2, platform, 0);
        vivid.formats = {{V4L2_PIX_FMT_YUYV, {{640, 480}}}, {V4L2_PIX_FMT_GREY, {}}};
        vivid.size_ranges = {
            {V4L2_PIX_FMT_GREY, V4L2_FRMSIZE_TYPE_STEPWISE, {16, 1920, 16, 16, 1080, 8}}};
        vivid.interval_range_type = V4L2_FRMIVAL_TYPE_CONTINUOUS;
        vivid.interval_range = {{1, 60}, {1, 1}, {1, 1}};

        add(10, platform, 1).open_error = EACCES;
        std::ofstream(dev_ / "v4l-subdev0");  // not a video node: skipped
    }

    static void write(const fs::path& p, const std::string& text) {
        std::ofstream(p) << text << "\n";
    }

    // /dev/videoN backed by a fake, and its sysfs entry under `device_dir`.
    FakeV4l2& add(int n, const fs::path& device_dir, int index) {
        const std::string name = "video" + std::to_string(n);
        std::ofstream(dev_ / name);
        const fs::path node = device_dir / "video4linux" / name;
        fs::create_directories(node);
        write(node / "index", std::to_string(index));
        fs::create_directory_symlink(fs::relative(device_dir, node), node / "device");
        fs::create_directory_symlink(fs::relative(node, sys_ / "class" / "video4linux"),
                                     sys_ / "class" / "video4linux" / name);
        auto fake = std::make_shared<FakeV4l2>();
        fake->path = (dev_ / name).string();
        nodes_.nodes.push_back(fake);
        return *fake;
    }

    std::vector<V4l2NodeInfo> list() { return listV4l2Nodes(nodes_, dev_.string(), sys_.string()); }
    [[nodiscard]] std::string dev(const std::string& name) const { return (dev_ / name).string(); }

    testing::TempDir root_{"device_list"};
    fs::path dev_ = root_.path() / "dev";
    fs::path sys_ = root_.path() / "sys";
    FakeNodes nodes_;
};

TEST_F(DeviceList, ListsEveryNodeInNumericOrder) {
    const auto nodes = list();
    ASSERT_EQ(nodes.size(), 4U);
    EXPECT_EQ(nodes[0].path, dev("video0"));
    EXPECT_EQ(nodes[1].path, dev("video1"));
    EXPECT_EQ(nodes[2].path, dev("video2"));
    EXPECT_EQ(nodes[3].path, dev("video10"));  // after video2, not after video1
    for (const auto& fake : nodes_.nodes) {
        EXPECT_EQ(fake->fd, -1) << fake->path << " left open";
        if (fake->open_error == 0) {
            EXPECT_EQ(fake->opens, 1);
            EXPECT_NE(fake->open_flags & O_NONBLOCK, 0);
        }
    }
}

TEST_F(DeviceList, CaptureNodeFormatsSizesAndRates) {
    const V4l2NodeInfo n = list()[0];
    EXPECT_TRUE(n.error.empty()) << n.error;
    EXPECT_EQ(n.driver, "fakecam");
    EXPECT_EQ(n.card, "Fake Camera");
    EXPECT_EQ(n.bus_info, "usb-0000:00:14.0-1");
    EXPECT_TRUE(n.capture);
    EXPECT_EQ(n.kind, "capture");
    ASSERT_EQ(n.formats.size(), 2U);
    EXPECT_EQ(n.formats[0].name, "YUYV");
    ASSERT_EQ(n.formats[0].sizes.size(), 2U);
    const V4l2FrameSize& vga = n.formats[0].sizes[0];
    EXPECT_TRUE(vga.size.discrete());
    EXPECT_EQ(vga.size.min_width, 640U);
    EXPECT_EQ(vga.size.min_height, 480U);
    EXPECT_EQ(vga.fps, (std::vector<double>{30.0, 15.0}));
    EXPECT_FALSE(vga.fpsRange());
    EXPECT_EQ(n.formats[0].sizes[1].fps, (std::vector<double>{10.0, 7.5}));
    EXPECT_EQ(n.formats[1].name, "MJPG");
    ASSERT_TRUE(n.usb);
    EXPECT_EQ(n.usb->vendor_id, 0x046d);
    EXPECT_EQ(n.usb->product_id, 0x0825);
    EXPECT_EQ(n.usb->port_path, "1-1");
    EXPECT_EQ(n.source, "v4l2:usb:046d:0825");
    EXPECT_EQ(describeV4l2Node(n), n.path +
                                       "  fakecam  \"Fake Camera\"  usb-0000:00:14.0-1  [USB "
                                       "046d:0825, 480 Mbit/s (high)]\n"
                                       "  YUYV 640x480 @ 30, 15 fps\n"
                                       "  YUYV 1280x720 @ 10, 7.5 fps\n"
                                       "  MJPG 1920x1080 @ 30, 15 fps\n"
                                       "  source = \"v4l2:usb:046d:0825\"\n");
}

TEST_F(DeviceList, MetadataNodeIsListedNotHidden) {
    const V4l2NodeInfo n = list()[1];
    EXPECT_TRUE(n.error.empty()) << n.error;
    EXPECT_FALSE(n.capture);
    EXPECT_EQ(n.kind, "metadata, not a capture node");
    EXPECT_TRUE(n.formats.empty());
    EXPECT_TRUE(n.source.empty());
    ASSERT_TRUE(n.usb);  // same camera as video0
    EXPECT_EQ(describeV4l2Node(n), n.path +
                                       "  fakecam  \"Fake Camera\"  usb-0000:00:14.0-1  [USB "
                                       "046d:0825, 480 Mbit/s (high)]\n"
                                       "  metadata, not a capture node\n");
}

TEST_F(DeviceList, StepwiseSizesAndRateRanges) {
    const V4l2NodeInfo n = list()[2];
    EXPECT_FALSE(n.usb);
    EXPECT_EQ(n.source, "v4l2:" + n.path);  // not USB: by path
    ASSERT_EQ(n.formats.size(), 2U);
    const V4l2FrameSize& yuyv = n.formats[0].sizes.at(0);
    EXPECT_TRUE(yuyv.fpsRange());
    EXPECT_DOUBLE_EQ(yuyv.min_fps, 1.0);
    EXPECT_DOUBLE_EQ(yuyv.max_fps, 60.0);
    ASSERT_EQ(n.formats[1].sizes.size(), 1U);
    const V4l2FrameSize& grey = n.formats[1].sizes[0];
    EXPECT_FALSE(grey.size.discrete());
    EXPECT_FALSE(grey.continuous);
    EXPECT_EQ(grey.size.max_width, 1920U);
    EXPECT_EQ(grey.size.step_height, 8U);
    const std::string text = describeV4l2Node(n);
    EXPECT_NE(text.find("  YUYV 640x480 @ 1-60 fps\n"), std::string::npos) << text;
    EXPECT_NE(text.find("  GREY 16x16..1920x1080 (step 16x8)\n"), std::string::npos) << text;
}

TEST_F(DeviceList, NodeThatCannotBeOpenedSaysWhy) {
    const V4l2NodeInfo n = list()[3];
    EXPECT_EQ(n.error, "permission denied — add the user to group video");
    EXPECT_FALSE(n.capture);
    EXPECT_EQ(describeV4l2Node(n), n.path + "  permission denied — add the user to group video\n");
}

TEST_F(DeviceList, SecondIdenticalCameraIsSelectedByPath) {
    // v4l2:usb:VID:PID picks the first camera with that id; the second needs its path.
    const fs::path usb2 = sys_ / "devices" / "pci0000:00" / "0000:00:14.0" / "usb1" / "1-2";
    fs::create_directories(usb2);
    write(usb2 / "idVendor", "046d");
    write(usb2 / "idProduct", "0825");
    add(3, usb2 / "1-2:1.0", 0);
    const auto nodes = list();
    ASSERT_EQ(nodes.size(), 5U);
    EXPECT_EQ(nodes[0].source, "v4l2:usb:046d:0825");
    EXPECT_EQ(nodes[3].path, dev("video3"));
    EXPECT_EQ(nodes[3].source, "v4l2:" + dev("video3"));
}

TEST(DeviceListPlain, NoDevDirectoryIsAnEmptyList) {
    FakeNodes none;
    EXPECT_TRUE(listV4l2Nodes(none, "/nonexistent/dev", "/nonexistent/sys").empty());
}

TEST(DeviceListPlain, FpsText) {
    EXPECT_EQ(fpsText(30.0), "30");
    EXPECT_EQ(fpsText(7.5), "7.5");
    EXPECT_EQ(fpsText(30000.0 / 1001.0), "29.97");
    EXPECT_EQ(fpsText(v4l2::fpsFromInterval(1000, 30000)), "30");
}

TEST(DeviceListPlain, GpioChipsOnThisMachine) {
    std::string error;
    const std::vector<GpioChipInfo> chips = listGpioChips(error);
    EXPECT_TRUE(error.empty()) << error;
    bool any = false;
    for (const auto& e : fs::directory_iterator("/dev")) {
        any = any || e.path().filename().string().rfind("gpiochip", 0) == 0;
    }
    if (!any) {
        EXPECT_TRUE(chips.empty());  // the build machines: no chips, no error, no crash
        return;
    }
    for (const GpioChipInfo& c : chips) {
        EXPECT_FALSE(c.path.empty());
        if (c.error.empty()) {
            EXPECT_EQ(c.lines.size(), c.line_count) << c.path;
        }
    }
}

TEST(DeviceListPlain, GpioChipText) {
    GpioChipInfo chip;
    chip.path = "/dev/gpiochip0";
    chip.name = "gpiochip0";
    chip.label = "gpio-sim.0-node0";
    chip.line_count = 3;
    chip.lines = {{0, "unnamed", "", false, false, false},
                  {1, "REST", "facebox", true, false, true},
                  {2, "LED", "", true, true, false}};
    EXPECT_EQ(describeGpioChip(chip),
              "gpiochip0  [gpio-sim.0-node0]  3 lines\n"
              "   0  unnamed  input\n"
              "   1  REST  input  active-low  used by \"facebox\"\n"
              "   2  LED  output  used\n");
    chip.error = "permission denied — add the user to group gpio";
    EXPECT_EQ(describeGpioChip(chip),
              "/dev/gpiochip0  permission denied — add the user to group gpio\n");
}

}  // namespace
}  // namespace facebox
