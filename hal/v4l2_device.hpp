// Internal to the V4L2 backend: one open device node with its mmap'd buffers, and the setup
// steps open() runs on it (v4l2_setup.cpp). V4l2Device is the RAII owner of the kernel
// resources: its destructor unmaps every buffer and closes the fd. FrameRefs hold it through
// a shared_ptr, so a frame still in the pipeline keeps its mapping valid after the camera
// closed; its release then just marks the buffer free (no ioctl on a closed stream).
#pragma once

#include <linux/videodev2.h>

#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "hal/camera.hpp"
#include "hal/v4l2_camera.hpp"
#include "hal/v4l2_logic.hpp"

namespace facebox {

class V4l2Device final : public FrameReleaser {
  public:
    V4l2Device(std::shared_ptr<V4l2Sys> sys, int fd, std::string path);
    ~V4l2Device() override;
    V4l2Device(const V4l2Device&) = delete;
    V4l2Device& operator=(const V4l2Device&) = delete;

    [[nodiscard]] int fd() const { return fd_; }
    [[nodiscard]] const std::string& path() const { return path_; }
    // ioctl, retried on EINTR. Returns 0 or the errno.
    int ioctl(unsigned long request, void* arg);

    // VIDIOC_REQBUFS + QUERYBUF + mmap. Returns 0 or the errno; `error` says which step failed.
    int allocate(int count, std::string& error);
    // VIDIOC_QBUF every buffer not on loan, then VIDIOC_STREAMON.
    int streamOn();
    // VIDIOC_STREAMOFF; the kernel hands every queued buffer back. Errors are ignored: this
    // runs on unplugged devices too.
    void streamOff();
    // VIDIOC_DQBUF; on success the buffer is on loan until requeue() or releaseFrame().
    int dequeue(v4l2_buffer& buffer);
    void requeue(std::uint32_t index) { releaseFrame(index); }
    void releaseFrame(std::uint32_t index) noexcept override;

    [[nodiscard]] const std::uint8_t* data(std::uint32_t index) const;
    [[nodiscard]] std::size_t length(std::uint32_t index) const;
    [[nodiscard]] int bufferCount() const { return static_cast<int>(buffers_.size()); }

  private:
    enum class BufferState { Idle, Queued, Loaned };
    struct Buffer {
        void* data = nullptr;
        std::size_t length = 0;
        BufferState state = BufferState::Idle;
    };
    int queueLocked(std::uint32_t index);

    std::shared_ptr<V4l2Sys> sys_;
    int fd_ = -1;
    std::string path_;
    std::mutex mutex_;  // buffers_ states and streaming_: releases come from other threads
    std::vector<Buffer> buffers_;
    bool streaming_ = false;
};

// ---- setup steps (v4l2_setup.cpp); each returns ok or a typed error ------------------------

CameraResult queryCapture(V4l2Device& dev, CameraInfo& info);
std::vector<v4l2::FormatDesc> enumerateFormats(V4l2Device& dev);

struct NegotiatedFormat {
    std::uint32_t fourcc = 0;
    std::uint32_t width = 0;
    std::uint32_t height = 0;
    std::uint32_t bytesperline = 0;
};
CameraResult setFormat(V4l2Device& dev, const std::vector<v4l2::FormatDesc>& offer,
                       std::uint32_t fourcc, std::uint32_t width, std::uint32_t height,
                       NegotiatedFormat& out);
// VIDIOC_S_PARM; returns the rate the driver chose, 0 if it does not say.
CameraResult setFrameRate(V4l2Device& dev, double fps, double& chosen);

std::vector<v4l2::ControlDesc> enumerateControls(V4l2Device& dev);
CameraResult applyControls(V4l2Device& dev, const V4l2Settings& settings, CameraInfo& info);

std::string errnoText(int err);
CameraResult ioctlFailure(const std::string& what, int err);

}  // namespace facebox
