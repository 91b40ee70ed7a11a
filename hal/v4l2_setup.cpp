// The V4L2 device owner (buffers, streaming) and the negotiation steps open() runs: QUERYCAP,
// format enumeration and S_FMT, S_PARM, controls. See v4l2_device.hpp.
#include <sys/mman.h>

#include <cerrno>
#include <cstring>

#include "hal/v4l2_device.hpp"

namespace facebox {

using v4l2::FormatDesc;
using v4l2::FrameSizeRange;

std::string errnoText(int err) {
    return std::strerror(err);
}

CameraResult ioctlFailure(const std::string& what, int err) {
    return CameraResult::failure(v4l2::errnoKind(err), what + ": " + errnoText(err));
}

// ---- V4l2Device ----------------------------------------------------------------------------

V4l2Device::V4l2Device(std::shared_ptr<V4l2Sys> sys, int fd, std::string path)
    : sys_(std::move(sys)), fd_(fd), path_(std::move(path)) {}

V4l2Device::~V4l2Device() {
    for (Buffer& b : buffers_) {
        if (b.data != nullptr) sys_->munmap(b.data, b.length);
    }
    // Closing the last fd (with no mappings left) frees the kernel's buffer queue.
    if (fd_ >= 0) sys_->close(fd_);
}

int V4l2Device::ioctl(unsigned long request, void* arg) {
    for (;;) {
        if (sys_->ioctl(fd_, request, arg) == 0) return 0;
        if (errno != EINTR) return errno;
    }
}

int V4l2Device::allocate(int count, std::string& error) {
    v4l2_requestbuffers req{};
    req.count = static_cast<std::uint32_t>(count);
    req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    req.memory = V4L2_MEMORY_MMAP;
    if (const int err = ioctl(VIDIOC_REQBUFS, &req); err != 0) {
        error = "VIDIOC_REQBUFS";
        return err;
    }
    if (req.count < 2) {
        error = "VIDIOC_REQBUFS gave " + std::to_string(req.count) + " buffer(s), need 2";
        return ENOMEM;
    }
    std::lock_guard lock(mutex_);
    buffers_.resize(req.count);
    for (std::uint32_t i = 0; i < req.count; ++i) {
        v4l2_buffer b{};
        b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
        b.memory = V4L2_MEMORY_MMAP;
        b.index = i;
        if (const int err = ioctl(VIDIOC_QUERYBUF, &b); err != 0) {
            error = "VIDIOC_QUERYBUF";
            return err;
        }
        void* p = sys_->mmap(b.length, fd_, b.m.offset);
        if (p == MAP_FAILED) {
            error = "mmap of buffer " + std::to_string(i);
            return errno;
        }
        buffers_[i].data = p;
        buffers_[i].length = b.length;
    }
    return 0;
}

int V4l2Device::queueLocked(std::uint32_t index) {
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    b.index = index;
    const int err = ioctl(VIDIOC_QBUF, &b);
    buffers_[index].state = err == 0 ? BufferState::Queued : BufferState::Idle;
    return err;
}

int V4l2Device::streamOn() {
    std::lock_guard lock(mutex_);
    for (std::uint32_t i = 0; i < buffers_.size(); ++i) {
        if (buffers_[i].state != BufferState::Idle) continue;
        if (const int err = queueLocked(i); err != 0) return err;
    }
    int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (const int err = ioctl(VIDIOC_STREAMON, &type); err != 0) return err;
    streaming_ = true;
    return 0;
}

void V4l2Device::streamOff() {
    std::lock_guard lock(mutex_);
    if (!streaming_) return;
    int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    ioctl(VIDIOC_STREAMOFF, &type);
    streaming_ = false;
    for (Buffer& b : buffers_) {
        if (b.state == BufferState::Queued) b.state = BufferState::Idle;
    }
}

int V4l2Device::dequeue(v4l2_buffer& buffer) {
    std::lock_guard lock(mutex_);
    buffer = v4l2_buffer{};
    buffer.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    buffer.memory = V4L2_MEMORY_MMAP;
    if (const int err = ioctl(VIDIOC_DQBUF, &buffer); err != 0) return err;
    if (buffer.index >= buffers_.size()) return EINVAL;
    buffers_[buffer.index].state = BufferState::Loaned;
    return 0;
}

void V4l2Device::releaseFrame(std::uint32_t index) noexcept {
    std::lock_guard lock(mutex_);
    if (index >= buffers_.size() || buffers_[index].state != BufferState::Loaned) return;
    buffers_[index].state = BufferState::Idle;
    // A failed QBUF (device gone) leaves it Idle; the next DQBUF reports the loss.
    if (streaming_) queueLocked(index);
}

const std::uint8_t* V4l2Device::data(std::uint32_t index) const {
    return static_cast<const std::uint8_t*>(buffers_[index].data);
}

std::size_t V4l2Device::length(std::uint32_t index) const {
    return buffers_[index].length;
}

// ---- capabilities and format ---------------------------------------------------------------

CameraResult queryCapture(V4l2Device& dev, CameraInfo& info) {
    v4l2_capability cap{};
    if (const int err = dev.ioctl(VIDIOC_QUERYCAP, &cap); err != 0) {
        if (err == ENOTTY) {
            return CameraResult::failure(CameraErrorKind::NoDevice,
                                         dev.path() + " is not a V4L2 device");
        }
        return ioctlFailure(dev.path() + ": VIDIOC_QUERYCAP", err);
    }
    info.driver = reinterpret_cast<const char*>(cap.driver);
    info.card = reinterpret_cast<const char*>(cap.card);
    info.bus_info = reinterpret_cast<const char*>(cap.bus_info);
    const std::uint32_t caps =
        (cap.capabilities & V4L2_CAP_DEVICE_CAPS) != 0 ? cap.device_caps : cap.capabilities;
    if ((caps & V4L2_CAP_VIDEO_CAPTURE) == 0) {
        // uvcvideo's metadata node, an output-only loopback with no producer yet, an M2M codec.
        std::string why = (caps & V4L2_CAP_VIDEO_CAPTURE_MPLANE) != 0
                              ? " is a multi-planar capture device (not supported; use libcamera:)"
                              : " is not a video capture device";
        return CameraResult::failure(CameraErrorKind::NoDevice,
                                     dev.path() + " (" + info.card + ")" + why);
    }
    if ((caps & V4L2_CAP_STREAMING) == 0) {
        return CameraResult::failure(
            CameraErrorKind::NoDevice,
            dev.path() + " (" + info.card + ") cannot stream (no mmap I/O)");
    }
    return CameraResult::success();
}

namespace {

std::vector<FrameSizeRange> enumerateSizes(V4l2Device& dev, std::uint32_t fourcc) {
    std::vector<FrameSizeRange> sizes;
    for (std::uint32_t i = 0;; ++i) {
        v4l2_frmsizeenum fs{};
        fs.index = i;
        fs.pixel_format = fourcc;
        if (dev.ioctl(VIDIOC_ENUM_FRAMESIZES, &fs) != 0) break;
        if (fs.type == V4L2_FRMSIZE_TYPE_DISCRETE) {
            sizes.push_back(FrameSizeRange::exact(fs.discrete.width, fs.discrete.height));
            continue;
        }
        const auto& s = fs.stepwise;
        const bool continuous = fs.type == V4L2_FRMSIZE_TYPE_CONTINUOUS;
        sizes.push_back({s.min_width, s.max_width, continuous ? 1 : s.step_width, s.min_height,
                         s.max_height, continuous ? 1 : s.step_height});
        break;  // stepwise and continuous have exactly one entry
    }
    return sizes;
}

}  // namespace

std::vector<FormatDesc> enumerateFormats(V4l2Device& dev) {
    std::vector<FormatDesc> formats;
    for (std::uint32_t i = 0;; ++i) {
        v4l2_fmtdesc fd{};
        fd.index = i;
        fd.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
        if (dev.ioctl(VIDIOC_ENUM_FMT, &fd) != 0) break;
        FormatDesc f;
        f.fourcc = fd.pixelformat;
        f.description = reinterpret_cast<const char*>(fd.description);
        f.sizes = enumerateSizes(dev, fd.pixelformat);
        formats.push_back(std::move(f));
    }
    return formats;
}

CameraResult setFormat(V4l2Device& dev, const std::vector<FormatDesc>& offer, std::uint32_t fourcc,
                       std::uint32_t width, std::uint32_t height, NegotiatedFormat& out) {
    if (auto why = v4l2::checkOffered(offer, fourcc, width, height, dev.path())) {
        return CameraResult::failure(CameraErrorKind::BadFormat, *why);
    }
    v4l2_format fmt{};
    fmt.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    fmt.fmt.pix.width = width;
    fmt.fmt.pix.height = height;
    fmt.fmt.pix.pixelformat = fourcc;
    fmt.fmt.pix.field = V4L2_FIELD_NONE;
    if (const int err = dev.ioctl(VIDIOC_S_FMT, &fmt); err != 0) {
        if (err == EBUSY) {
            return CameraResult::failure(
                CameraErrorKind::Busy,
                dev.path() + " is in use by another program (VIDIOC_S_FMT: " + errnoText(err) +
                    ")");
        }
        if (err == EINVAL) {
            return CameraResult::failure(CameraErrorKind::BadFormat,
                                         dev.path() + " refused " + v4l2::fourccToString(fourcc) +
                                             " " + std::to_string(width) + "x" +
                                             std::to_string(height) + " (it offers " +
                                             v4l2::describeOffer(offer) + ")");
        }
        return ioctlFailure(dev.path() + ": VIDIOC_S_FMT", err);
    }
    const v4l2_pix_format& p = fmt.fmt.pix;
    if (auto why = v4l2::checkNegotiated(offer, fourcc, width, height, p.pixelformat, p.width,
                                         p.height, dev.path())) {
        return CameraResult::failure(CameraErrorKind::BadFormat, *why);
    }
    if (p.field != V4L2_FIELD_NONE && p.field != V4L2_FIELD_ANY) {
        return CameraResult::failure(CameraErrorKind::BadFormat,
                                     dev.path() + " delivers interlaced fields (field " +
                                         std::to_string(p.field) + "); progressive frames needed");
    }
    out.fourcc = p.pixelformat;
    out.width = p.width;
    out.height = p.height;
    out.bytesperline = p.bytesperline != 0 ? p.bytesperline : p.width * 2;
    if (fourcc == V4L2_PIX_FMT_YUYV && out.bytesperline < p.width * 2) {
        return CameraResult::failure(CameraErrorKind::BadFormat,
                                     dev.path() + " reports " + std::to_string(p.bytesperline) +
                                         " bytes per YUYV line for width " +
                                         std::to_string(p.width));
    }
    return CameraResult::success();
}

CameraResult setFrameRate(V4l2Device& dev, double fps, double& chosen) {
    chosen = 0.0;
    v4l2_streamparm parm{};
    parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (const int err = dev.ioctl(VIDIOC_G_PARM, &parm); err != 0) {
        // Drivers without G_PARM (ENOTTY) just run at their own rate.
        if (v4l2::errnoKind(err) == CameraErrorKind::NoDevice) {
            return ioctlFailure(dev.path() + ": VIDIOC_G_PARM", err);
        }
        return CameraResult::success();
    }
    if ((parm.parm.capture.capability & V4L2_CAP_TIMEPERFRAME) != 0) {
        const auto [num, den] = v4l2::intervalFromFps(fps);
        parm.parm.capture.timeperframe.numerator = num;
        parm.parm.capture.timeperframe.denominator = den;
        if (const int err = dev.ioctl(VIDIOC_S_PARM, &parm); err != 0) {
            if (v4l2::errnoKind(err) == CameraErrorKind::NoDevice) {
                return ioctlFailure(dev.path() + ": VIDIOC_S_PARM", err);
            }
            dev.ioctl(VIDIOC_G_PARM, &parm);  // keep the driver's current rate
        }
    }
    const v4l2_fract& t = parm.parm.capture.timeperframe;
    chosen = v4l2::fpsFromInterval(t.numerator, t.denominator);
    return CameraResult::success();
}

}  // namespace facebox
