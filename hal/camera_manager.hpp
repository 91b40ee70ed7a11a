// The camera state machine the daemon runs: it owns one Camera and keeps it streaming through
// unplugs, cable knocks and dead drivers, the way ustreamer does — report, retry, never hang.
//
//   Absent    no device (open failed with NoDevice), or not tried yet; retried every second
//   Opening   the device is there but opening failed otherwise (busy, bad format, bad
//             control, I/O); the error is in status(), retried every second
//   Streaming frames flow; no frame for frame_timeout (2 s) -> Lost with a Timeout error
//   Lost      it was streaming and went away (read() said Lost) or timed out; the camera is
//             closed at once and reopened at the next retry (1 s later); after a timeout
//             options.on_timeout runs in between (where the daemon resets a USB camera)
//
// A device that comes back is streaming again within retry_interval plus one open (well
// under 2 s); poke() (libusb hotplug, an HTTP "retry now") makes the next tick retry at once.
//
// The daemon's camera thread drives it from one poll loop, nothing here blocks:
//
//   pollfd fds[] = {{mgr.frameFd(), POLLIN}, {mgr.wakeFd(), POLLIN}, ...};  // frameFd may be -1
//   poll(fds, n, mgr.timeoutMs());
//   if (fds[0].revents != 0)        // POLLIN, or POLLERR/POLLHUP on an unplugged node
//       while ((r = mgr.read(ref)) != ReadResult::WouldBlock && r != ReadResult::Lost)
//           if (r == ReadResult::Ok) handOff(std::move(ref));     // latest wins
//   mgr.tick();                     // every iteration: retries, frame timeout, pokes
//
// Rebuild the pollfd set every iteration: frameFd() changes with every reconnect and is -1
// while there is no stream. poke() and status() are thread-safe; everything else belongs to
// the camera thread. Give the manager a thread of its own: no call waits on a frame, but an
// open() runs the driver's USB control transfers (uvcvideo allows them seconds on a wedged
// camera), and that must stall only the camera thread. status() never waits for it.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include "hal/camera.hpp"

namespace facebox {

using CameraFactory = std::function<std::unique_ptr<Camera>()>;
using MonotonicClock = std::function<std::int64_t()>;  // ns

struct CameraStatus;

struct CameraManagerOptions {
    int retry_interval_ms = 1000;
    int frame_timeout_ms = 2000;
    MonotonicClock clock;  // empty: CLOCK_MONOTONIC (tests inject a fake)
    // Called on the camera thread once per frame timeout, after the camera was closed and
    // before the next open: the place for a USB reset (hal/usb_camera's UsbResetPolicy).
    // It gets the status with the Timeout error and the info of the open that timed out.
    std::function<void(const CameraStatus&)> on_timeout;
};

// A consistent snapshot for the status page, logs and the LED.
struct CameraStatus {
    CameraState state = CameraState::Absent;
    bool streaming = false;            // false means "no camera" to a user
    std::optional<CameraError> error;  // why it is not streaming (or the last loss)
    std::string error_text;            // describe(*error), "" if none
    CameraInfo info;                   // of the last successful open
    std::uint64_t frames = 0;          // all frames since start, over every reconnect
    std::uint64_t bad_frames = 0;
    std::uint64_t dropped = 0;
    std::uint64_t timeouts = 0;  // frame timeouts (a USB reset policy counts these)
    std::uint64_t losses = 0;    // times streaming ended by loss or timeout
    std::uint64_t open_attempts = 0;
    std::int64_t state_since_ns = 0;  // when the current state began
    std::int64_t last_frame_ns = 0;   // arrival (clock) time of the last frame, 0 if none
};

class CameraManager {
  public:
    // Calls the factory once, now (a malformed source string throws facebox::Error here, at
    // start-up). The first open attempt happens at the first tick().
    explicit CameraManager(const CameraFactory& factory, CameraManagerOptions options = {});
    ~CameraManager();
    CameraManager(const CameraManager&) = delete;
    CameraManager& operator=(const CameraManager&) = delete;

    // Retries when due (or poked), detects frame timeouts. Cheap; call it every iteration.
    void tick();
    // The camera's fd while streaming, else -1 (poll ignores negative fds).
    [[nodiscard]] int frameFd() const;
    // Readable after poke(); tick() drains it.
    [[nodiscard]] int wakeFd() const { return wake_fd_; }
    // Milliseconds until tick() has something to do (retry or timeout deadline), >= 0.
    [[nodiscard]] int timeoutMs() const;
    // Non-blocking. Lost is handled here (camera closed, retry scheduled); the caller just
    // stops reading. Returns WouldBlock when not streaming.
    ReadResult read(FrameRef& out);
    // Retry at the next tick instead of waiting for the timer. Thread-safe.
    void poke();

    [[nodiscard]] CameraStatus status() const;  // thread-safe
    [[nodiscard]] CameraState state() const { return state_; }
    [[nodiscard]] Camera& camera() { return *camera_; }

  private:
    std::int64_t now() const;
    void attempt(std::int64_t now);
    void loseCamera(const CameraError& error, std::int64_t now);
    void setState(CameraState state, std::optional<CameraError> error, std::int64_t now);
    void syncCounters();

    CameraManagerOptions options_;
    std::unique_ptr<Camera> camera_;
    CameraState state_ = CameraState::Absent;
    std::int64_t next_retry_ns_ = 0;
    std::int64_t last_frame_ns_ = 0;
    int wake_fd_ = -1;
    std::atomic<bool> poked_{false};

    mutable std::mutex status_mutex_;
    CameraStatus status_;
};

}  // namespace facebox
