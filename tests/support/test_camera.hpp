// A scripted camera for tests of everything that drives a Camera (the CameraManager, the
// daemon loop): frames on demand or at a fixed rate through a pollable fd, bad frames, and a
// cable to pull. unplug() makes a streaming read() return Lost (NoDevice) and open() fail
// with NoDevice until replug(), exactly what the V4L2 backend reports for a real unplug, so
// reconnect logic is tested here and only the kernel side is left to the VM (issue 6).
//
// The script calls (queue*, unplug, replug, freeze, failOpen) are thread-safe: a test may
// pull the cable from its own thread while another thread runs the loop.
#pragma once

#include <atomic>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <span>

#include "hal/camera.hpp"

namespace facebox {

struct TestCameraOptions {
    int width = 64;
    int height = 48;
    // 0: a frame is ready only when the test queues one (fd is an eventfd);
    // > 0: a frame every 1/fps seconds (fd is a timerfd), until frozen or unplugged.
    double fps = 0.0;
    // Fills each frame (YUYV, width * height * 2 bytes) given its sequence number; empty: Y
    // is the sequence number, chroma neutral. Runs on the thread that calls read().
    std::function<void(std::uint64_t sequence, std::span<std::uint8_t> yuyv)> render;
};

class TestCamera final : public Camera {
  public:
    explicit TestCamera(TestCameraOptions options = {});
    ~TestCamera() override;
    TestCamera(const TestCamera&) = delete;
    TestCamera& operator=(const TestCamera&) = delete;

    // ---- script ----
    void queueFrames(int count = 1);
    void queueBadFrame();
    void unplug();
    void replug();
    // Plugged in but silent: no frames are produced (the frame-timeout case).
    void freeze(bool frozen);
    // open() fails with this error (until called again with nullopt).
    void failOpen(std::optional<CameraError> error);
    [[nodiscard]] bool plugged() const { return plugged_.load(); }
    [[nodiscard]] int opens() const { return opens_.load(); }

    // ---- Camera ----
    CameraResult open() override;
    CameraResult start() override;
    void stop() override;
    void close() override;
    [[nodiscard]] int fd() const override;
    ReadResult read(FrameRef& out) override;

  private:
    enum class Item { Frame, Bad };
    void signalLocked();
    void drainLocked();
    ReadResult produce(FrameRef& out);

    TestCameraOptions options_;
    std::shared_ptr<FrameSlots> slots_;
    mutable std::mutex mutex_;  // queue_, fd_, open_error_
    std::deque<Item> queue_;
    std::optional<CameraError> open_error_;
    int fd_ = -1;
    std::atomic<bool> plugged_{true};
    std::atomic<bool> frozen_{false};
    std::atomic<int> opens_{0};
    std::uint64_t sequence_ = 0;
};

}  // namespace facebox
