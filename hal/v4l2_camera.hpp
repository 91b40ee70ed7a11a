// The V4L2 camera backend, on the kernel API itself (linux/videodev2.h, ioctl, mmap; no
// libv4l): UVC webcams on the box, and vivid / v4l2loopback in the VM tests (issue 6), which
// drive this very code unchanged.
//
// open():  resolve v4l2:/dev/videoN or v4l2:usb:VID:PID (sysfs) -> open O_NONBLOCK|O_CLOEXEC
//          -> VIDIOC_QUERYCAP (single-planar capture with streaming) -> VIDIOC_ENUM_FMT /
//          ENUM_FRAMESIZES -> VIDIOC_S_FMT YUYV or MJPG at the configured size, checked against
//          the driver's answer -> VIDIOC_S_PARM frame rate (the driver's choice is reported,
//          not an error) -> [camera.controls] by v4l2-ctl name via VIDIOC_QUERY_EXT_CTRL /
//          VIDIOC_S_EXT_CTRLS, in file order, read back with VIDIOC_G_EXT_CTRLS -> 4 mmap
//          buffers (VIDIOC_REQBUFS / QUERYBUF).
// start(): VIDIOC_QBUF the free buffers, VIDIOC_STREAMON.
// read():  VIDIOC_DQBUF (non-blocking). YUYV frames are handed out zero-copy: the FrameRef
//          queues the buffer back when it dies. MJPEG frames are decoded (hal/mjpeg_decoder)
//          into a slot of their own and the kernel buffer goes back at once.
//          V4L2_BUF_FLAG_ERROR, empty or short buffers and corrupt JPEGs are BadFrame;
//          ENODEV / EIO (and any other DQBUF failure) are Lost.
//
// All kernel access goes through V4l2Sys, the kernel by default; tests substitute a fake
// device to run these code paths without /dev/video*.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "hal/camera.hpp"
#include "hal/v4l2_logic.hpp"

namespace facebox {

// The system calls the backend makes. errno carries failures, as with the real calls.
class V4l2Sys {
  public:
    virtual ~V4l2Sys() = default;
    virtual int open(const char* path, int flags) = 0;
    virtual int close(int fd) = 0;
    virtual int ioctl(int fd, unsigned long request, void* arg) = 0;
    // mmap(nullptr, length, PROT_READ | PROT_WRITE, MAP_SHARED, fd, offset); MAP_FAILED on error.
    virtual void* mmap(std::size_t length, int fd, std::int64_t offset) = 0;
    virtual int munmap(void* address, std::size_t length) = 0;
};

// The real kernel.
std::shared_ptr<V4l2Sys> kernelV4l2Sys();

struct V4l2Settings {
    std::string source = "v4l2:/dev/video0";  // v4l2:/dev/videoN | v4l2:usb:VID:PID
    int width = 1280;
    int height = 720;
    double fps = 30.0;
    std::string pixel_format = "YUYV";                           // "YUYV" | "MJPG"
    std::vector<std::pair<std::string, std::int64_t>> controls;  // applied in this order
    int controls_line = 0;
    int buffers = 4;
    std::string sysfs_root = "/sys";
    std::string dev_root = "/dev";
    std::shared_ptr<V4l2Sys> sys;  // nullptr: kernelV4l2Sys()
};

V4l2Settings v4l2Settings(const CameraConfig& config, const CameraOptions& options);

class V4l2Device;
class MjpegDecoder;

class V4l2Camera final : public Camera {
  public:
    explicit V4l2Camera(V4l2Settings settings);
    ~V4l2Camera() override;
    V4l2Camera(const V4l2Camera&) = delete;
    V4l2Camera& operator=(const V4l2Camera&) = delete;

    CameraResult open() override;
    CameraResult start() override;
    void stop() override;
    void close() override;
    [[nodiscard]] int fd() const override;
    ReadResult read(FrameRef& out) override;

  private:
    CameraResult resolvePath(std::string& path);
    CameraResult openSteps(const std::string& path);
    CameraResult failWith(const CameraResult& result);
    ReadResult badFrame(std::uint32_t index, std::string message);
    ReadResult deliverYuyv(std::uint32_t index, std::uint32_t bytesused, FrameView view,
                           FrameRef& out);
    ReadResult deliverMjpeg(std::uint32_t index, std::uint32_t bytesused, FrameView view,
                            FrameRef& out);
    ReadResult lose(int err);

    V4l2Settings settings_;
    // settings_.source read once, at construction (nullopt: source_error_ says why; open()
    // reports it as NoDevice), so a reconnect never parses the string again.
    std::optional<v4l2::V4l2Source> source_;
    std::string source_error_;
    std::shared_ptr<V4l2Sys> sys_;
    std::shared_ptr<V4l2Device> dev_;
    std::uint32_t fourcc_ = 0;
    std::uint32_t bytesperline_ = 0;
    std::unique_ptr<MjpegDecoder> decoder_;
    std::shared_ptr<FrameSlots> decoded_;
    std::optional<std::uint32_t> last_sequence_;
};

}  // namespace facebox
