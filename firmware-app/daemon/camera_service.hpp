// The camera side of the daemon, one job: keep frames coming. Owns the CameraManager (open,
// retry, read; hal/camera_manager.hpp), the USB reset policy (a camera that keeps timing out
// is reset between close and reopen, once a minute at most), libusb hotplug (a UVC camera
// plugged in is reopened at once), the inotify watch on /dev (a video or media node appearing,
// on any bus, retries at once) and its thread ("fb-camera"), which polls the camera fd, the
// manager's wake fd, the watch and its own stop eventfd, and puts every frame it reads into the
// LatestMailbox the pipeline takes from (latest wins).
#pragma once

#include <atomic>
#include <chrono>
#include <future>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "firmware-app/daemon/channels.hpp"
#include "firmware-app/config/config.hpp"
#include "hal/camera_manager.hpp"
#include "hal/fd.hpp"
#include "hal/usb_camera.hpp"

namespace facebox {

class CameraService {
  public:
    // `factory` and `options` as CameraManager takes them (empty: the config's camera, with the
    // USB reset as the timeout hook). Builds the camera: a malformed source throws Error.
    CameraService(const Config& config, CameraFactory factory, CameraManagerOptions options,
                  LatestMailbox<FrameRef>& frames);
    ~CameraService();
    CameraService(const CameraService&) = delete;
    CameraService& operator=(const CameraService&) = delete;

    // USB hotplug (for V4L2 sources), then the camera thread.
    void start();
    // Thread-safe: the thread sees it at its next poll.
    void requestStop();
    void join();
    // After join(): closes the camera on a thread of its own, waiting at most `deadline`;
    // false if it did not close in time (a driver stuck in its stop: the caller exits without
    // waiting, the kernel releases the device with the process).
    bool closeWithin(std::chrono::milliseconds deadline);

    [[nodiscard]] CameraStatus status() const { return manager_->status(); }
    // The streaming frame rate, 0 without a stream; cheap enough for every frame.
    [[nodiscard]] double fps() const { return fps_.load(std::memory_order_relaxed); }
    // "on", "off: why", or "" for sources without USB hotplug.
    [[nodiscard]] std::string hotplugText() const;
    [[nodiscard]] CameraManager& manager() { return *manager_; }

  private:
    void loop();

    const Config& config_;
    LatestMailbox<FrameRef>& frames_;
    std::unique_ptr<CameraManager> manager_;
    UsbResetPolicy reset_policy_;  // camera thread only
    std::unique_ptr<UsbHotplug> hotplug_;
    mutable std::mutex hotplug_mutex_;
    std::string hotplug_text_;  // under hotplug_mutex_
    EventFd stop_;
    std::atomic<bool> stopping_{false};
    std::atomic<double> fps_{0.0};
    std::thread thread_;
    std::shared_future<void> closed_;
};

}  // namespace facebox
