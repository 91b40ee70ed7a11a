// The preview behind /preview.mjpeg and /snapshot.jpg: a thread of its own that, only while
// someone watches (an MJPEG viewer, or a snapshot asked for in the last 2 s), takes the
// daemon's preview copy (at most http.preview_fps a second: the daemon's tap limits it),
// renders and JPEG-encodes it (net/preview.hpp), and hands each new picture to `on_jpeg`.
// While the camera is absent it renders the NO CAMERA card twice a second. It waits on events
// (a viewer arriving, a snapshot asked for, the daemon's next preview frame), never polls.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

#include "firmware-app/config/config.hpp"
#include "firmware-app/net/box_api.hpp"

namespace facebox::net {

using Jpeg = std::shared_ptr<const std::vector<std::uint8_t>>;

class PreviewService {
  public:
    // `on_jpeg` runs on the preview thread for every new picture (post it to a loop).
    PreviewService(BoxApi& box, const Config& config, std::function<void(Jpeg)> on_jpeg);
    ~PreviewService();
    PreviewService(const PreviewService&) = delete;
    PreviewService& operator=(const PreviewService&) = delete;

    void start();
    void stop();

    // Thread-safe.
    void setViewers(int viewers);
    void wantSnapshot();  // renders for the next 2 s
    [[nodiscard]] std::uint64_t frames() const;

  private:
    void run();

    BoxApi& box_;
    const Config& config_;
    std::function<void(Jpeg)> on_jpeg_;
    mutable std::mutex mutex_;
    std::condition_variable wake_;
    int viewers_ = 0;
    std::int64_t snapshot_until_ns_ = 0;
    bool running_ = false;
    std::uint64_t frames_ = 0;
    std::thread thread_;
};

}  // namespace facebox::net
