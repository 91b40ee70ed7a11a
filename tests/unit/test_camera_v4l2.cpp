// The V4L2 backend's real code over a fake device (tests/support/fake_v4l2.hpp): negotiation
// and its errors, controls by name in file order, zero-copy YUYV frames whose FrameRefs give
// the buffer back, MJPEG decoding, bad frames, drops, unplug and replug. One test runs on a
// real /dev/video* and skips when there is none (always, on the build machines; the VM
// harness of issue 6 has vivid and v4l2loopback).
#include <gtest/gtest.h>
#include <poll.h>
#include <turbojpeg.h>

#include <cstdlib>
#include <filesystem>
#include <memory>

#include "hal/camera_manager.hpp"
#include "hal/v4l2_camera.hpp"
#include "tests/support/fake_v4l2.hpp"

namespace facebox {
namespace {

using testing::FakeV4l2;

struct Rig {
    std::shared_ptr<FakeV4l2> fake = std::make_shared<FakeV4l2>();
    V4l2Settings settings;
    Rig() {
        settings.source = "v4l2:/dev/video7";
        settings.width = 640;
        settings.height = 480;
        settings.fps = 30;
        settings.sys = fake;
    }
    std::unique_ptr<V4l2Camera> camera() { return std::make_unique<V4l2Camera>(settings); }
    std::vector<std::uint8_t> yuyvFrame(std::uint8_t fill) const {
        return std::vector<std::uint8_t>(fake->sizeimage, fill);
    }
};

bool readable(int fd, int timeout_ms = 200) {
    pollfd p{fd, POLLIN, 0};
    return ::poll(&p, 1, timeout_ms) == 1;
}

TEST(V4l2Fake, NegotiatesAndStreamsYuyvZeroCopy) {
    Rig rig;
    rig.fake->line_padding = 64;  // the stride must come from the driver
    auto cam = rig.camera();
    ASSERT_TRUE(cam->open()) << describe(*cam->lastError());
    EXPECT_EQ(cam->state(), CameraState::Opening);
    EXPECT_EQ(cam->fd(), -1);  // not pollable until streaming
    const CameraInfo& info = cam->info();
    EXPECT_EQ(info.driver, "fakecam");
    EXPECT_EQ(info.card, "Fake Camera");
    EXPECT_EQ(info.device, "/dev/video7");
    EXPECT_EQ(info.pixel_format, "YUYV");
    EXPECT_EQ(info.width, 640);
    EXPECT_DOUBLE_EQ(info.fps, 30.0);
    EXPECT_EQ(info.controls.size(), 5U);  // control classes are not controls

    ASSERT_TRUE(cam->start());
    ASSERT_GE(cam->fd(), 0);
    EXPECT_EQ(rig.fake->queuedCount(), 4U);
    FrameRef ref;
    EXPECT_EQ(cam->read(ref), ReadResult::WouldBlock);
    ASSERT_TRUE(rig.fake->deliver(rig.yuyvFrame(0x42)));
    ASSERT_TRUE(readable(cam->fd()));
    ASSERT_EQ(cam->read(ref), ReadResult::Ok);
    EXPECT_EQ(ref.view().format, PixelFormat::Yuyv);
    EXPECT_EQ(ref.view().stride[0], 640 * 2 + 64);
    EXPECT_EQ(ref.view().plane[0][1000], 0x42);
    EXPECT_EQ(ref.view().sequence, 0U);
    EXPECT_GT(ref.view().timestamp_ns, 0);
    EXPECT_EQ(cam->info().timestamps, "monotonic");
    EXPECT_EQ(rig.fake->queuedCount(), 3U);  // on loan to us
    ref.reset();
    EXPECT_EQ(rig.fake->queuedCount(), 4U);  // VIDIOC_QBUF on release
    EXPECT_EQ(cam->counters().frames, 1U);
    cam->close();
    EXPECT_EQ(rig.fake->fd, -1);
    EXPECT_EQ(rig.fake->mapped, 0);
}

TEST(V4l2Fake, HeldFramesStarveTheDriverUntilReleased) {
    Rig rig;
    auto cam = rig.camera();
    ASSERT_TRUE(cam->open());
    ASSERT_TRUE(cam->start());
    std::vector<FrameRef> held(4);
    for (auto& r : held) {
        ASSERT_TRUE(rig.fake->deliver(rig.yuyvFrame(1)));
        ASSERT_EQ(cam->read(r), ReadResult::Ok);
    }
    EXPECT_FALSE(rig.fake->deliver(rig.yuyvFrame(2)));  // dropped by the "hardware"
    held[1].reset();
    ASSERT_TRUE(rig.fake->deliver(rig.yuyvFrame(3)));
    FrameRef r;
    ASSERT_EQ(cam->read(r), ReadResult::Ok);
    EXPECT_EQ(r.view().sequence, 5U);
    EXPECT_EQ(cam->counters().dropped, 1U);  // the sequence gap
}

TEST(V4l2Fake, FrameRefOutlivesCloseAndDestruction) {
    Rig rig;
    auto cam = rig.camera();
    ASSERT_TRUE(cam->open());
    ASSERT_TRUE(cam->start());
    ASSERT_TRUE(rig.fake->deliver(rig.yuyvFrame(0x77)));
    FrameRef ref;
    ASSERT_EQ(cam->read(ref), ReadResult::Ok);
    cam->close();
    cam.reset();
    // The pipeline may still be reading: mapping and fd stay until the frame is released.
    EXPECT_EQ(ref.view().plane[0][12345], 0x77);
    EXPECT_GT(rig.fake->mapped, 0);
    EXPECT_GE(rig.fake->fd, 0);
    ref.reset();
    EXPECT_EQ(rig.fake->mapped, 0);
    EXPECT_EQ(rig.fake->fd, -1);
}

TEST(V4l2Fake, MjpgOnAYuyvOnlyDeviceIsABadFormat) {
    Rig rig;
    rig.settings.pixel_format = "MJPG";
    auto cam = rig.camera();
    const CameraResult r = cam->open();
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error->kind, CameraErrorKind::BadFormat);
    EXPECT_EQ(r.error->message, "MJPG requested but /dev/video7 offers only YUYV");
    EXPECT_EQ(cam->state(), CameraState::Absent);
    EXPECT_EQ(rig.fake->fd, -1);  // nothing left open
}

TEST(V4l2Fake, SizeNotOfferedIsABadFormat) {
    Rig rig;
    rig.settings.width = 1920;
    rig.settings.height = 1080;
    auto cam = rig.camera();
    const CameraResult r = cam->open();
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error->kind, CameraErrorKind::BadFormat);
    EXPECT_EQ(r.error->message, "/dev/video7 offers YUYV at 640x480, 1280x720, not at 1920x1080");
}

TEST(V4l2Fake, TheDriversFrameRateIsReported) {
    Rig rig;
    rig.settings.fps = 60;
    auto cam = rig.camera();
    ASSERT_TRUE(cam->open());
    EXPECT_DOUBLE_EQ(cam->info().fps, 30.0);
    EXPECT_DOUBLE_EQ(cam->info().requested_fps, 60.0);
}

TEST(V4l2Fake, ControlsAreSetByNameInFileOrderAndReadBack) {
    Rig rig;
    rig.settings.controls = {{"auto_exposure", 1},        // manual first ...
                             {"exposure_absolute", 400},  // ... then exposure (old name)
                             {"white_balance_automatic", 0},
                             {"power_line_frequency", 2}};
    auto cam = rig.camera();
    ASSERT_TRUE(cam->open()) << describe(*cam->lastError());
    const auto& applied = cam->info().applied;
    ASSERT_EQ(applied.size(), 4U);
    EXPECT_EQ(applied[1], std::make_pair(std::string("exposure_time_absolute"), std::int64_t{400}));
    EXPECT_EQ(applied[3].second, 2);
    EXPECT_EQ(rig.fake->controls[6].value, 400);
    for (const CameraControl& c : cam->info().controls) {
        if (c.name == "exposure_time_absolute") {
            EXPECT_FALSE(c.inactive);  // flags re-read after setting auto_exposure
        } else if (c.name == "power_line_frequency") {
            EXPECT_EQ(c.menu.size(), 3U);
        } else if (c.name == "auto_exposure") {
            EXPECT_EQ(c.menu.size(), 2U);  // holes skipped
        }
    }
}

TEST(V4l2Fake, ControlErrorsAreTypedAndSayWhy) {
    Rig rig;
    rig.settings.controls_line = 9;
    rig.settings.controls = {{"zoom_absolute", 1}};
    auto r = rig.camera()->open();
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error->kind, CameraErrorKind::BadControl);
    EXPECT_EQ(r.error->message,
              "[camera.controls] line 9: /dev/video7 has no control \"zoom_absolute\"; its "
              "controls are: brightness, white_balance_automatic, power_line_frequency, "
              "auto_exposure, exposure_time_absolute");

    rig.settings.controls = {{"brightness", 100}};
    r = rig.camera()->open();
    ASSERT_FALSE(r);
    EXPECT_NE(r.error->message.find("brightness = 100: out of range -64..64"), std::string::npos)
        << r.error->message;

    // Exposure before auto exposure is off: the driver refuses, the message says what to do.
    rig.settings.controls = {{"exposure_time_absolute", 400}, {"auto_exposure", 1}};
    r = rig.camera()->open();
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error->kind, CameraErrorKind::BadControl);
    EXPECT_NE(r.error->message.find("turn that mode off first"), std::string::npos)
        << r.error->message;
    EXPECT_EQ(rig.fake->fd, -1);
}

TEST(V4l2Fake, BusyAndNonCaptureNodes) {
    Rig rig;
    rig.fake->busy = true;
    auto r = rig.camera()->open();
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error->kind, CameraErrorKind::Busy);
    rig.fake->busy = false;
    rig.fake->capture = false;  // uvcvideo's metadata node
    r = rig.camera()->open();
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error->kind, CameraErrorKind::NoDevice);
    EXPECT_NE(r.error->message.find("not a video capture device"), std::string::npos);
    rig.settings.source = "v4l2:/dev/video99";
    r = rig.camera()->open();
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error->kind, CameraErrorKind::NoDevice);
}

TEST(V4l2Fake, CallsInTheWrongStateAreErrors) {
    Rig rig;
    auto cam = rig.camera();
    const CameraResult r = cam->start();
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error->message, "start() called while the camera is absent");
    FrameRef ref;
    EXPECT_EQ(cam->read(ref), ReadResult::WouldBlock);
    ASSERT_TRUE(cam->open());
    EXPECT_FALSE(cam->open());
}

TEST(V4l2Fake, DamagedAndShortFramesAreSkipped) {
    Rig rig;
    auto cam = rig.camera();
    ASSERT_TRUE(cam->open());
    ASSERT_TRUE(cam->start());
    FrameRef ref;
    ASSERT_TRUE(rig.fake->deliver(rig.yuyvFrame(1), V4L2_BUF_FLAG_ERROR));
    EXPECT_EQ(cam->read(ref), ReadResult::BadFrame);
    EXPECT_EQ(cam->lastError()->kind, CameraErrorKind::BadFrame);
    ASSERT_TRUE(rig.fake->deliver(std::vector<std::uint8_t>(1000, 1)));
    EXPECT_EQ(cam->read(ref), ReadResult::BadFrame);
    EXPECT_EQ(rig.fake->queuedCount(), 4U);  // both went straight back to the driver
    ASSERT_TRUE(rig.fake->deliver(rig.yuyvFrame(9)));
    EXPECT_EQ(cam->read(ref), ReadResult::Ok);
    EXPECT_EQ(cam->counters().bad_frames, 2U);
    EXPECT_EQ(cam->counters().frames, 1U);
}

TEST(V4l2Fake, UnplugMidStreamIsLostAndReplugReopens) {
    Rig rig;
    auto cam = rig.camera();
    ASSERT_TRUE(cam->open());
    ASSERT_TRUE(cam->start());
    FrameRef ref;
    ASSERT_TRUE(rig.fake->deliver(rig.yuyvFrame(1)));
    ASSERT_EQ(cam->read(ref), ReadResult::Ok);
    ref.reset();
    rig.fake->unplug();
    ASSERT_TRUE(readable(cam->fd()));  // the loop wakes up
    EXPECT_EQ(cam->read(ref), ReadResult::Lost);
    EXPECT_EQ(cam->state(), CameraState::Lost);
    EXPECT_EQ(cam->lastError()->kind, CameraErrorKind::NoDevice);
    EXPECT_EQ(cam->fd(), -1);  // a dead node must not make the loop spin
    cam->close();
    EXPECT_EQ(rig.fake->fd, -1);
    EXPECT_EQ(cam->open().error->kind, CameraErrorKind::NoDevice);
    rig.fake->replug();
    ASSERT_TRUE(cam->open());
    ASSERT_TRUE(cam->start());
    ASSERT_TRUE(rig.fake->deliver(rig.yuyvFrame(2)));
    EXPECT_EQ(cam->read(ref), ReadResult::Ok);
}

std::vector<std::uint8_t> jpeg422(int w, int h, std::uint8_t luma) {
    std::vector<std::uint8_t> y(static_cast<std::size_t>(w) * h, luma);
    std::vector<std::uint8_t> c(static_cast<std::size_t>(w / 2) * h, 128);
    const unsigned char* planes[3] = {y.data(), c.data(), c.data()};
    tjhandle t = tjInitCompress();
    unsigned char* out = nullptr;
    unsigned long size = 0;
    tjCompressFromYUVPlanes(t, planes, w, nullptr, h, TJSAMP_422, &out, &size, 90, 0);
    std::vector<std::uint8_t> jpeg(out, out + size);
    tjFree(out);
    tjDestroy(t);
    return jpeg;
}

TEST(V4l2Fake, MjpegFramesAreDecodedAndCorruptOnesSkipped) {
    Rig rig;
    rig.fake->formats = {{V4L2_PIX_FMT_YUYV, {{640, 480}}}, {V4L2_PIX_FMT_MJPEG, {{640, 480}}}};
    rig.settings.pixel_format = "MJPG";
    auto cam = rig.camera();
    ASSERT_TRUE(cam->open()) << describe(*cam->lastError());
    EXPECT_EQ(cam->info().pixel_format, "MJPG");
    ASSERT_TRUE(cam->start());
    const auto good = jpeg422(640, 480, 200);
    FrameRef a;
    ASSERT_TRUE(rig.fake->deliver(good));
    ASSERT_EQ(cam->read(a), ReadResult::Ok);
    EXPECT_EQ(a.view().format, PixelFormat::Yuv422p);
    EXPECT_EQ(a.view().width, 640);
    EXPECT_NEAR(a.view().plane[0][5000], 16 + 200 * 219 / 255, 2);
    EXPECT_EQ(rig.fake->queuedCount(), 4U);  // the JPEG buffer went back at once

    ASSERT_TRUE(rig.fake->deliver({good.begin(), good.begin() + 1000}));  // truncated
    FrameRef b;
    EXPECT_EQ(cam->read(b), ReadResult::BadFrame);
    EXPECT_NE(cam->lastError()->message.find("truncated"), std::string::npos);
    const auto other_size = jpeg422(320, 240, 10);
    ASSERT_TRUE(rig.fake->deliver(other_size));
    EXPECT_EQ(cam->read(b), ReadResult::BadFrame);
    ASSERT_TRUE(rig.fake->deliver(good));
    ASSERT_EQ(cam->read(b), ReadResult::Ok);
    EXPECT_NE(a.view().plane[0], b.view().plane[0]);  // a is still ours, b has its own slot
    EXPECT_EQ(cam->counters().bad_frames, 2U);
}

TEST(V4l2Fake, ManagerRidesOutUnplugsOfAV4l2Device) {
    Rig rig;
    std::int64_t now = 1'000'000'000;
    CameraManagerOptions o;
    o.clock = [&] { return now; };
    CameraManager mgr([&] { return rig.camera(); }, o);
    mgr.tick();
    ASSERT_EQ(mgr.state(), CameraState::Streaming) << mgr.status().error_text;
    for (int cycle = 0; cycle < 5; ++cycle) {
        ASSERT_TRUE(rig.fake->deliver(rig.yuyvFrame(5)));
        FrameRef ref;
        ASSERT_EQ(mgr.read(ref), ReadResult::Ok);
        rig.fake->unplug();
        EXPECT_EQ(mgr.read(ref), ReadResult::Lost);
        EXPECT_EQ(ref.view().plane[0][100], 5);  // the frame still held stays readable
        EXPECT_EQ(mgr.state(), CameraState::Lost);
        EXPECT_EQ(mgr.frameFd(), -1);
        now += 1'000'000'000;
        mgr.tick();
        EXPECT_EQ(mgr.state(), CameraState::Absent);
        EXPECT_FALSE(mgr.status().streaming);
        rig.fake->replug();
        now += 1'000'000'000;
        mgr.tick();
        ASSERT_EQ(mgr.state(), CameraState::Streaming) << mgr.status().error_text;
    }
    EXPECT_EQ(mgr.status().losses, 5U);
}

// The only test that needs a real V4L2 node: FACEBOX_TEST_V4L2 names one (v4l2:/dev/videoN),
// else /dev/video0 is tried. No node: skipped (the build machines have none).
TEST(V4l2Real, StreamsFromARealNode) {
    const char* env = std::getenv("FACEBOX_TEST_V4L2");
    const std::string source = env != nullptr ? env : "v4l2:/dev/video0";
    if (!std::filesystem::exists(source.substr(5))) {
        GTEST_SKIP() << "no V4L2 device " << source.substr(5)
                     << " on this machine; the VM harness (issue 6) runs the backend on vivid";
    }
    V4l2Settings s;
    s.source = source;
    s.width = 640;
    s.height = 480;
    V4l2Camera cam(s);
    const CameraResult r = cam.open();
    if (!r && r.error->kind == CameraErrorKind::BadFormat) {
        GTEST_SKIP() << describe(*r.error);
    }
    ASSERT_TRUE(r) << describe(*r.error);
    ASSERT_TRUE(cam.start());
    std::int64_t last = 0;
    for (int got = 0; got < 5;) {
        ASSERT_TRUE(readable(cam.fd(), 3000)) << "no frame in 3 s";
        FrameRef ref;
        const ReadResult rr = cam.read(ref);
        ASSERT_NE(rr, ReadResult::Lost) << describe(*cam.lastError());
        if (rr != ReadResult::Ok) continue;
        EXPECT_GT(ref.view().timestamp_ns, last);
        last = ref.view().timestamp_ns;
        ++got;
    }
}

}  // namespace
}  // namespace facebox
