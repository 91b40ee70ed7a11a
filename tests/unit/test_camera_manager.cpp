// Cameras as the daemon's loop sees them: the source adapter paces files and the demo through
// a pollable timerfd; the TestCamera's script; the CameraManager's state machine with a fake
// clock (retry, poke, frame timeout) and in real time on a loop thread (unplug and replug 5
// times mid-stream: "no camera" while unplugged, streaming again within 2 s, no call blocks).
#include <gtest/gtest.h>
#include <poll.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <thread>

#include "hal/camera_manager.hpp"
#include "hal/source_camera.hpp"
#include "../support/test_camera.hpp"

namespace facebox {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;

bool readable(int fd, int timeout_ms) {
    pollfd p{fd, POLLIN, 0};
    return ::poll(&p, 1, timeout_ms) == 1;
}

fs::path yuyvFile(int frames) {
    const fs::path p =
        fs::temp_directory_path() / ("facebox_cam_" + std::to_string(::getpid()) + ".yuyv");
    std::ofstream out(p, std::ios::binary);
    for (int f = 0; f < frames; ++f) out << std::string(8 * 4 * 2, static_cast<char>('a' + f));
    return p;
}

TEST(SourceCamera, FilesArePacedThroughThePollableFd) {
    const fs::path file = yuyvFile(10);
    CameraConfig c;
    c.source = "yuyv:" + file.string() + "@8x4";
    c.width = 8;
    c.height = 4;
    c.fps = 50;
    auto cam = makeCamera(c, nullptr);
    ASSERT_TRUE(cam->open()) << describe(*cam->lastError());
    EXPECT_EQ(cam->info().backend, "replay");
    EXPECT_EQ(cam->fd(), -1);
    const auto started = Clock::now();
    ASSERT_TRUE(cam->start());
    ASSERT_GE(cam->fd(), 0);
    FrameRef ref;
    const ReadResult first = cam->read(ref);
    // The timer has not fired yet, unless this machine was too busy to read within a period.
    if (Clock::now() - started < milliseconds(15)) {
        EXPECT_EQ(first, ReadResult::WouldBlock);
    }

    const auto t0 = Clock::now();
    std::vector<std::int64_t> stamps;
    std::uint64_t expect_seq = first == ReadResult::Ok ? 1 : 0;
    if (first == ReadResult::Ok) stamps.push_back(ref.view().timestamp_ns);
    while (Clock::now() - t0 < milliseconds(1000)) {
        if (!readable(cam->fd(), 100)) continue;
        const ReadResult r = cam->read(ref);
        if (r == ReadResult::WouldBlock) continue;
        ASSERT_EQ(r, ReadResult::Ok);
        // The file loops like a camera that never ends; numbering goes on.
        EXPECT_EQ(ref.view().sequence, expect_seq);
        EXPECT_EQ(ref.view().plane[0][0], 'a' + static_cast<int>(expect_seq % 10));
        ++expect_seq;
        stamps.push_back(ref.view().timestamp_ns);
    }
    // 50 fps, with slack for a loaded machine (CI runs the VM scenarios beside this); one frame
    // per tick shows in the stamps below, whole periods apart and never repeated.
    EXPECT_GE(stamps.size(), 25U);
    EXPECT_LE(stamps.size(), 52U);
    for (std::size_t i = 1; i < stamps.size(); ++i) {
        // Stamped with the tick's due time: whole periods apart.
        EXPECT_EQ((stamps[i] - stamps[0]) % 20'000'000, 0) << i;
        EXPECT_GT(stamps[i], stamps[i - 1]);
    }
    cam->close();
    EXPECT_EQ(cam->fd(), -1);
    fs::remove(file);
}

TEST(SourceCamera, SizeMismatchIsABadFormat) {
    const fs::path file = yuyvFile(2);
    CameraConfig c;
    c.source = "yuyv:" + file.string() + "@8x4";
    c.width = 1280;
    c.height = 720;
    auto cam = makeCamera(c, nullptr);
    const CameraResult r = cam->open();
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error->kind, CameraErrorKind::BadFormat);
    EXPECT_NE(r.error->message.find("is 8x4 but [camera] asks for 1280x720"), std::string::npos);
    fs::remove(file);
}

Layout tinyLayout() {
    Layout l;
    l.regions = {"face"};
    l.markers = {{"a", MarkerColor::Blue, {100.0F, 100.0F}, 24, 24, 0},
                 {"b", MarkerColor::Green, {180.0F, 120.0F}, 24, 24, 0}};
    l.groups = {{"wiggle", 0}};
    l.blendshapes = {{"jawOpen", 0, {1.0F, 0.0F}}, {"jawLeft", 0, {0.0F, 1.0F}}};
    return l;
}

TEST(SourceCamera, DemoIsPacedOnceAtTheConfiguredRate) {
    const Layout layout = tinyLayout();
    CameraConfig c;
    c.source = "demo:";
    c.width = 320;
    c.height = 240;
    c.fps = 25;
    auto cam = makeCamera(c, &layout);
    ASSERT_TRUE(cam->open()) << describe(*cam->lastError());
    EXPECT_EQ(cam->info().backend, "demo");
    ASSERT_TRUE(cam->start());
    const auto t0 = Clock::now();
    int frames = 0;
    FrameRef ref;
    while (frames < 10) {
        ASSERT_TRUE(readable(cam->fd(), 1000));
        if (cam->read(ref) != ReadResult::Ok) continue;
        EXPECT_EQ(ref.view().format, PixelFormat::Yuyv);
        EXPECT_EQ(ref.view().width, 320);
        ++frames;
    }
    const auto ms = std::chrono::duration_cast<milliseconds>(Clock::now() - t0).count();
    EXPECT_GE(ms, 360);  // 10 frames at 25 fps: 400 ms ...
    EXPECT_LT(ms, 700);  // ... not twice that (a demo pacing itself as well)
}

TEST(TestCameraScript, FramesBadFramesAndTheCable) {
    TestCamera cam;
    ASSERT_TRUE(cam.open());
    ASSERT_TRUE(cam.start());
    FrameRef ref;
    EXPECT_FALSE(readable(cam.fd(), 0));
    EXPECT_EQ(cam.read(ref), ReadResult::WouldBlock);
    cam.queueFrames(2);
    cam.queueBadFrame();
    ASSERT_TRUE(readable(cam.fd(), 0));
    EXPECT_EQ(cam.read(ref), ReadResult::Ok);
    EXPECT_EQ(ref.view().sequence, 0U);
    EXPECT_EQ(cam.read(ref), ReadResult::Ok);
    EXPECT_EQ(ref.view().plane[0][0], 1);
    EXPECT_EQ(cam.read(ref), ReadResult::BadFrame);
    EXPECT_FALSE(readable(cam.fd(), 0));  // drained: level-triggered like a device
    cam.unplug();
    ASSERT_TRUE(readable(cam.fd(), 0));  // the loop is woken to read the loss
    EXPECT_EQ(cam.read(ref), ReadResult::Lost);
    EXPECT_EQ(cam.lastError()->kind, CameraErrorKind::NoDevice);
    cam.close();
    EXPECT_EQ(cam.open().error->kind, CameraErrorKind::NoDevice);
    cam.replug();
    cam.failOpen(CameraError{CameraErrorKind::Busy, "in use"});
    EXPECT_EQ(cam.open().error->kind, CameraErrorKind::Busy);
    cam.failOpen(std::nullopt);
    EXPECT_TRUE(cam.open());
}

// The manager over a TestCamera, with a clock the test moves.
struct ManagerRig {
    std::int64_t now = 5'000'000'000;
    TestCamera* cam = nullptr;
    std::unique_ptr<CameraManager> mgr;
    explicit ManagerRig(TestCameraOptions o = {}) {
        CameraManagerOptions mo;
        mo.clock = [this] { return now; };
        mgr = std::make_unique<CameraManager>(
            [this, o] {
                auto c = std::make_unique<TestCamera>(o);
                cam = c.get();
                return c;
            },
            mo);
    }
    void advanceMs(int ms) { now += static_cast<std::int64_t>(ms) * 1'000'000; }
    ReadResult frame(FrameRef& ref) {
        cam->queueFrames(1);
        return mgr->read(ref);
    }
};

TEST(CameraManagerTest, StreamsFromTheFirstTick) {
    ManagerRig rig;
    EXPECT_EQ(rig.mgr->state(), CameraState::Absent);
    EXPECT_EQ(rig.mgr->frameFd(), -1);
    EXPECT_EQ(rig.mgr->timeoutMs(), 0);  // first attempt is due
    rig.mgr->tick();
    ASSERT_EQ(rig.mgr->state(), CameraState::Streaming);
    EXPECT_GE(rig.mgr->frameFd(), 0);
    EXPECT_EQ(rig.mgr->timeoutMs(), 2000);  // until the frame timeout
    FrameRef ref;
    for (int i = 0; i < 3; ++i) ASSERT_EQ(rig.frame(ref), ReadResult::Ok);
    rig.cam->queueBadFrame();
    EXPECT_EQ(rig.mgr->read(ref), ReadResult::BadFrame);
    const CameraStatus s = rig.mgr->status();
    EXPECT_TRUE(s.streaming);
    EXPECT_EQ(s.frames, 3U);
    EXPECT_EQ(s.bad_frames, 1U);
    EXPECT_EQ(s.info.backend, "test");
    EXPECT_TRUE(s.error_text.empty());
}

TEST(CameraManagerTest, NoCameraWhileAbsentRetriedEverySecondAndOnPoke) {
    ManagerRig rig;
    rig.cam->unplug();
    rig.mgr->tick();
    EXPECT_EQ(rig.mgr->state(), CameraState::Absent);
    CameraStatus s = rig.mgr->status();
    EXPECT_FALSE(s.streaming);
    ASSERT_TRUE(s.error);
    EXPECT_EQ(s.error->kind, CameraErrorKind::NoDevice);
    EXPECT_EQ(s.error_text, "no device: test camera is unplugged");
    EXPECT_EQ(rig.mgr->timeoutMs(), 1000);
    rig.advanceMs(999);
    rig.mgr->tick();
    EXPECT_EQ(rig.mgr->status().open_attempts, 1U);  // not yet
    rig.advanceMs(1);
    rig.mgr->tick();
    EXPECT_EQ(rig.mgr->status().open_attempts, 2U);
    rig.cam->replug();
    rig.mgr->poke();  // hotplug: no need to wait for the timer
    ASSERT_TRUE(readable(rig.mgr->wakeFd(), 0));
    rig.mgr->tick();
    EXPECT_EQ(rig.mgr->state(), CameraState::Streaming);
    EXPECT_FALSE(readable(rig.mgr->wakeFd(), 0));  // tick drained it
}

TEST(CameraManagerTest, UnplugMidStreamIsLostThenAbsentThenBack) {
    ManagerRig rig;
    rig.mgr->tick();
    FrameRef ref;
    ASSERT_EQ(rig.frame(ref), ReadResult::Ok);
    rig.cam->unplug();
    EXPECT_EQ(rig.mgr->read(ref), ReadResult::Lost);
    EXPECT_EQ(rig.mgr->state(), CameraState::Lost);
    EXPECT_EQ(rig.mgr->frameFd(), -1);
    EXPECT_EQ(rig.cam->state(), CameraState::Absent);  // closed at once
    EXPECT_EQ(rig.mgr->status().losses, 1U);
    rig.mgr->tick();  // retry not due yet
    EXPECT_EQ(rig.mgr->state(), CameraState::Lost);
    rig.advanceMs(1000);
    rig.mgr->tick();
    EXPECT_EQ(rig.mgr->state(), CameraState::Absent);
    rig.cam->replug();
    rig.advanceMs(1000);
    rig.mgr->tick();
    EXPECT_EQ(rig.mgr->state(), CameraState::Streaming);
    EXPECT_EQ(rig.frame(ref), ReadResult::Ok);
    EXPECT_FALSE(rig.mgr->status().error);  // cleared once streaming again
}

TEST(CameraManagerTest, NoFrameForTwoSecondsIsATimeout) {
    ManagerRig rig;
    rig.mgr->tick();
    FrameRef ref;
    ASSERT_EQ(rig.frame(ref), ReadResult::Ok);
    rig.cam->freeze(true);
    rig.advanceMs(1999);
    rig.mgr->tick();
    EXPECT_EQ(rig.mgr->state(), CameraState::Streaming);
    EXPECT_EQ(rig.mgr->timeoutMs(), 1);
    rig.advanceMs(1);
    rig.mgr->tick();
    ASSERT_EQ(rig.mgr->state(), CameraState::Lost);
    CameraStatus s = rig.mgr->status();
    EXPECT_EQ(s.error->kind, CameraErrorKind::Timeout);
    EXPECT_EQ(s.error->message, "no frame from test: for 2000 ms");
    EXPECT_EQ(s.timeouts, 1U);
    rig.cam->freeze(false);
    rig.advanceMs(1000);
    rig.mgr->tick();
    EXPECT_EQ(rig.mgr->state(), CameraState::Streaming);  // reopened
    EXPECT_EQ(rig.cam->opens(), 2);
}

// An open slower than the frame timeout (the demo camera builds its scene in open(): seconds
// under emulation) still streams: the timeout runs from the start of streaming, not from the
// tick that began the open. Here every clock read after the open began is 5 s later.
TEST(CameraManagerTest, AnOpenSlowerThanTheFrameTimeoutStillStreams) {
    const std::int64_t start = 5'000'000'000;
    TestCamera* cam = nullptr;
    CameraManagerOptions mo;
    mo.clock = [&] { return cam != nullptr && cam->opens() > 0 ? start + 5'000'000'000 : start; };
    CameraManager mgr(
        [&] {
            auto c = std::make_unique<TestCamera>();
            cam = c.get();
            return c;
        },
        mo);
    mgr.tick();
    ASSERT_EQ(mgr.state(), CameraState::Streaming);
    mgr.tick();
    EXPECT_EQ(mgr.state(), CameraState::Streaming);
    EXPECT_EQ(mgr.status().timeouts, 0U);
    EXPECT_EQ(mgr.timeoutMs(), 2000);
    cam->queueFrames(1);
    FrameRef ref;
    EXPECT_EQ(mgr.read(ref), ReadResult::Ok);
}

TEST(CameraManagerTest, OtherOpenErrorsKeepRetryingWithTheReason) {
    ManagerRig rig;
    rig.cam->failOpen(CameraError{CameraErrorKind::BadControl, "no control \"zoom\""});
    rig.mgr->tick();
    EXPECT_EQ(rig.mgr->state(), CameraState::Opening);
    EXPECT_EQ(rig.mgr->status().error_text, "bad control: no control \"zoom\"");
    rig.cam->failOpen(std::nullopt);
    rig.advanceMs(1000);
    rig.mgr->tick();
    EXPECT_EQ(rig.mgr->state(), CameraState::Streaming);
}

// Real time, default intervals (retry 1 s, timeout 2 s): a loop thread runs the manager as
// the daemon will, the test thread pulls the cable 5 times.
TEST(CameraManagerTest, ReconnectsFiveTimesInRealTimeAndNeverBlocks) {
    TestCamera* cam = nullptr;
    CameraManager mgr([&cam] {
        auto c = std::make_unique<TestCamera>(TestCameraOptions{64, 48, 100.0});
        cam = c.get();
        return c;
    });
    std::atomic<bool> stop{false};
    std::atomic<std::int64_t> worst_call_us{0};
    std::atomic<std::uint64_t> frames{0};
    std::thread loop([&] {
        FrameRef latest;
        while (!stop.load()) {
            pollfd fds[2] = {{mgr.frameFd(), POLLIN, 0}, {mgr.wakeFd(), POLLIN, 0}};
            ::poll(fds, 2, std::min(mgr.timeoutMs(), 50));
            const auto t0 = Clock::now();
            if (fds[0].fd >= 0 && fds[0].revents != 0) {
                FrameRef ref;
                ReadResult r;
                while ((r = mgr.read(ref)) != ReadResult::WouldBlock && r != ReadResult::Lost) {
                    if (r == ReadResult::Ok) {
                        latest = std::move(ref);  // latest wins
                        ++frames;
                    }
                }
            }
            mgr.tick();
            const auto us =
                std::chrono::duration_cast<std::chrono::microseconds>(Clock::now() - t0).count();
            if (us > worst_call_us.load()) worst_call_us.store(us);
        }
    });
    const auto waitFor = [](auto pred, int ms) {
        const auto end = Clock::now() + milliseconds(ms);
        while (!pred()) {
            if (Clock::now() > end) return false;
            std::this_thread::sleep_for(milliseconds(5));
        }
        return true;
    };
    ASSERT_TRUE(waitFor([&] { return mgr.status().streaming && frames.load() > 5; }, 2000));
    for (int cycle = 0; cycle < 5; ++cycle) {
        const std::uint64_t before = frames.load();
        ASSERT_TRUE(waitFor([&] { return frames.load() > before + 5; }, 1000)) << cycle;
        cam->unplug();
        ASSERT_TRUE(waitFor([&] { return !mgr.status().streaming; }, 500)) << cycle;
        std::this_thread::sleep_for(milliseconds(300 + 150 * cycle));  // unplugged a while
        const CameraStatus s = mgr.status();
        EXPECT_FALSE(s.streaming) << cycle;  // "no camera"
        EXPECT_TRUE(s.state == CameraState::Lost || s.state == CameraState::Absent) << cycle;
        const auto replugged = Clock::now();
        cam->replug();
        ASSERT_TRUE(waitFor([&] { return mgr.status().streaming; }, 2000)) << cycle;
        EXPECT_LT(Clock::now() - replugged, milliseconds(2000)) << cycle;
    }
    stop.store(true);
    loop.join();
    EXPECT_EQ(mgr.status().losses, 5U);
    EXPECT_LT(worst_call_us.load(), 50'000) << "a manager call blocked";
}

}  // namespace
}  // namespace facebox
