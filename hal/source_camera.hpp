// Offline frame sources (demo:, yuyv: files, video files and image sequences) made to look
// exactly like a camera to the daemon's poll loop: a timerfd ticks at the configured rate and
// is the camera's fd(), read() answers WouldBlock until it has fired, frames come out as
// FrameRefs with CLOCK_MONOTONIC timestamps (the tick's due time) like a V4L2 device's.
//
// Pacing happens here only: the demo underneath is a DemoSource with realtime = false, so it
// is never paced twice. Files loop forever (a camera does not end): at the end the source is
// reopened and sequence numbers keep counting. If the consumer falls behind, missed ticks are
// not replayed in a burst; the stream just continues from the next frame, as a camera drops.
// Frames are copied from the source into a few slots (FrameSlots) because a FrameSource's
// view is only valid until its next read(), while a FrameRef may live on in the pipeline.
#pragma once

#include <functional>
#include <memory>
#include <string>

#include "hal/camera.hpp"
#include "hal/frame_source.hpp"

namespace facebox {

using SourceFactory = std::function<std::unique_ptr<FrameSource>()>;

struct SourceCameraSettings {
    std::string backend = "replay";  // "demo" | "replay", for CameraInfo
    std::string source;              // the source string, for messages
    double fps = 30.0;               // pacing rate
    int width = 0;                   // expected size; 0 = whatever the source has
    int height = 0;
    int slots = 4;
};

class SourceCamera final : public Camera {
  public:
    SourceCamera(SourceFactory factory, SourceCameraSettings settings);
    ~SourceCamera() override;
    SourceCamera(const SourceCamera&) = delete;
    SourceCamera& operator=(const SourceCamera&) = delete;

    CameraResult open() override;
    CameraResult start() override;
    void stop() override;
    void close() override;
    [[nodiscard]] int fd() const override;
    ReadResult read(FrameRef& out) override;

  private:
    ReadResult lose(CameraErrorKind kind, std::string message);
    ReadResult nextSourceFrame(FrameView& view);
    bool reopenSource(std::string& error);

    SourceFactory factory_;
    SourceCameraSettings settings_;
    std::unique_ptr<FrameSource> source_;
    std::shared_ptr<FrameSlots> slots_;
    int timer_fd_ = -1;
    std::int64_t epoch_ns_ = 0;  // due time of tick 1
    std::int64_t period_ns_ = 0;
    std::uint64_t ticks_ = 0;
    std::uint64_t sequence_offset_ = 0;  // frames of earlier passes over a looped file
    std::uint64_t next_sequence_ = 0;
};

}  // namespace facebox
