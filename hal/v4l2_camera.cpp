// V4L2 camera: lifecycle and streaming (see v4l2_camera.hpp; negotiation in v4l2_setup.cpp
// and v4l2_controls.cpp). Every call is non-blocking: the node is opened O_NONBLOCK, so
// VIDIOC_DQBUF answers EAGAIN instead of waiting, and an unplugged device answers ENODEV.
#include "hal/v4l2_camera.hpp"
#include "hal/clock.hpp"

#include <fcntl.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cerrno>
#include <ctime>

#include "hal/mjpeg_decoder.hpp"
#include "hal/usb_camera.hpp"
#include "hal/v4l2_device.hpp"
#include "hal/v4l2_logic.hpp"

namespace facebox {

namespace {

class KernelSys final : public V4l2Sys {
  public:
    int open(const char* path, int flags) override { return ::open(path, flags); }
    int close(int fd) override { return ::close(fd); }
    int ioctl(int fd, unsigned long request, void* arg) override {
        return ::ioctl(fd, request, arg);
    }
    void* mmap(std::size_t length, int fd, std::int64_t offset) override {
        return ::mmap(nullptr, length, PROT_READ | PROT_WRITE, MAP_SHARED, fd,
                      static_cast<off_t>(offset));
    }
    int munmap(void* address, std::size_t length) override { return ::munmap(address, length); }
};

}  // namespace

std::shared_ptr<V4l2Sys> kernelV4l2Sys() {
    static const std::shared_ptr<V4l2Sys> sys = std::make_shared<KernelSys>();
    return sys;
}

V4l2Settings v4l2Settings(const CameraConfig& config, const CameraOptions& options) {
    V4l2Settings s;
    s.source = config.source;
    s.width = config.width;
    s.height = config.height;
    s.fps = config.fps;
    s.pixel_format = config.pixel_format;
    s.controls = config.controls;
    s.controls_line = config.controls_line;
    s.sysfs_root = options.sysfs_root;
    s.dev_root = options.dev_root;
    return s;
}

V4l2Camera::V4l2Camera(V4l2Settings settings)
    : settings_(std::move(settings)), sys_(settings_.sys ? settings_.sys : kernelV4l2Sys()) {
    info_.backend = "v4l2";
    info_.device = settings_.source;
    info_.requested_fps = settings_.fps;
    source_ = v4l2::parseV4l2Source(settings_.source, source_error_);
}

V4l2Camera::~V4l2Camera() {
    close();
}

CameraResult V4l2Camera::failWith(const CameraResult& result) {
    error_ = result.error;
    return result;
}

CameraResult V4l2Camera::resolvePath(std::string& path) {
    if (!source_) return CameraResult::failure(CameraErrorKind::NoDevice, source_error_);
    if (!source_->usb) {
        path = source_->path;
        return CameraResult::success();
    }
    std::string error;
    const auto node =
        v4l2::findUsbVideoNode(settings_.sysfs_root, settings_.dev_root, *source_->usb, error);
    if (!node) return CameraResult::failure(CameraErrorKind::NoDevice, error);
    path = *node;
    return CameraResult::success();
}

CameraResult V4l2Camera::open() {
    if (state_ != CameraState::Absent) return wrongState("open");
    std::string path;
    if (auto r = resolvePath(path); !r) return failWith(r);
    const int fd = sys_->open(path.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0) {
        const int err = errno;
        std::string hint;
        if (err == EACCES) hint = " (is facebox's user in group video?)";
        return failWith(
            CameraResult::failure(v4l2::errnoKind(err), path + ": " + errnoText(err) + hint));
    }
    dev_ = std::make_shared<V4l2Device>(sys_, fd, path);
    info_.device = path;
    info_.usb = usbInfoForVideoNode(path, settings_.sysfs_root);
    if (auto r = openSteps(path); !r) {
        dev_.reset();  // unmaps and closes
        return failWith(r);
    }
    state_ = CameraState::Opening;
    return CameraResult::success();
}

CameraResult V4l2Camera::openSteps(const std::string& path) {
    if (auto r = queryCapture(*dev_, info_); !r) return r;
    const std::uint32_t want = v4l2::fourccFromName(settings_.pixel_format);
    if (want == 0) {
        return CameraResult::failure(
            CameraErrorKind::BadFormat,
            "pixel_format \"" + settings_.pixel_format + "\": expected \"YUYV\" or \"MJPG\"");
    }
    const std::vector<v4l2::FormatDesc> offer = enumerateFormats(*dev_);
    NegotiatedFormat fmt;
    if (auto r = setFormat(*dev_, offer, want, static_cast<std::uint32_t>(settings_.width),
                           static_cast<std::uint32_t>(settings_.height), fmt);
        !r) {
        return r;
    }
    fourcc_ = fmt.fourcc;
    bytesperline_ = fmt.bytesperline;
    info_.width = static_cast<int>(fmt.width);
    info_.height = static_cast<int>(fmt.height);
    info_.pixel_format = v4l2::fourccToString(fmt.fourcc);
    if (auto r = setFrameRate(*dev_, settings_.fps, info_.fps); !r) return r;
    if (auto r = applyControls(*dev_, settings_, info_); !r) return r;
    std::string step;
    if (const int err = dev_->allocate(settings_.buffers, step); err != 0) {
        if (err == EBUSY) {
            return CameraResult::failure(CameraErrorKind::Busy,
                                         path + " is in use by another program (" + step + ")");
        }
        return ioctlFailure(path + ": " + step, err);
    }
    if (fourcc_ == V4L2_PIX_FMT_MJPEG) {
        if (!decoder_) decoder_ = std::make_unique<MjpegDecoder>();
        // One more slot than kernel buffers: the pipeline and the latest-wins hand-off can
        // each hold a frame without starving the decoder.
        decoded_ = std::make_shared<FrameSlots>(dev_->bufferCount() + 2);
    }
    info_.timestamps.clear();
    info_.description = info_.card + " (" + info_.driver + ") " + path + ", " +
                        std::to_string(info_.width) + "x" + std::to_string(info_.height) + " " +
                        info_.pixel_format;
    if (info_.usb) {
        info_.description +=
            ", USB " + v4l2::toString({info_.usb->vendor_id, info_.usb->product_id});
        if (!info_.usb->speed.empty()) info_.description += " at " + info_.usb->speed;
    }
    return CameraResult::success();
}

CameraResult V4l2Camera::start() {
    if (state_ != CameraState::Opening) return wrongState("start");
    last_sequence_.reset();
    if (const int err = dev_->streamOn(); err != 0) {
        dev_->streamOff();
        return failWith(ioctlFailure(dev_->path() + ": VIDIOC_STREAMON", err));
    }
    state_ = CameraState::Streaming;
    return CameraResult::success();
}

void V4l2Camera::stop() {
    if (state_ != CameraState::Streaming) return;
    dev_->streamOff();
    state_ = CameraState::Opening;
}

void V4l2Camera::close() {
    if (dev_) dev_->streamOff();
    // FrameRefs still out keep the device (mappings, fd) alive until they are released.
    dev_.reset();
    decoded_.reset();
    state_ = CameraState::Absent;
}

int V4l2Camera::fd() const {
    return state_ == CameraState::Streaming && dev_ ? dev_->fd() : -1;
}

ReadResult V4l2Camera::lose(int err) {
    state_ = CameraState::Lost;
    const std::string path = dev_ ? dev_->path() : info_.device;
    std::string why = path + ": VIDIOC_DQBUF: " + errnoText(err);
    if (err == ENODEV || err == EIO) why += " (unplugged?)";
    error_ =
        CameraError{v4l2::errnoKind(err) == CameraErrorKind::NoDevice ? CameraErrorKind::NoDevice
                                                                      : CameraErrorKind::Io,
                    why};
    return ReadResult::Lost;
}

ReadResult V4l2Camera::badFrame(std::uint32_t index, std::string message) {
    dev_->requeue(index);
    ++counters_.bad_frames;
    error_ = CameraError{CameraErrorKind::BadFrame, std::move(message)};
    return ReadResult::BadFrame;
}

ReadResult V4l2Camera::read(FrameRef& out) {
    if (state_ == CameraState::Lost) return ReadResult::Lost;
    if (state_ != CameraState::Streaming) return ReadResult::WouldBlock;
    v4l2_buffer b{};
    if (const int err = dev_->dequeue(b); err != 0) {
        return v4l2::errnoMeansLost(err) ? lose(err) : ReadResult::WouldBlock;
    }
    if (last_sequence_ && b.sequence > *last_sequence_ + 1) {
        counters_.dropped += b.sequence - *last_sequence_ - 1;
    }
    last_sequence_ = b.sequence;
    if ((b.flags & V4L2_BUF_FLAG_ERROR) != 0) {
        return badFrame(b.index, "frame " + std::to_string(b.sequence) + " flagged as damaged");
    }
    if (b.bytesused == 0) return badFrame(b.index, "empty frame " + std::to_string(b.sequence));
    bool from_kernel = false;
    FrameView view;
    view.width = info_.width;
    view.height = info_.height;
    view.sequence = b.sequence;
    view.timestamp_ns = v4l2::frameTimestampNs(b.flags, b.timestamp.tv_sec, b.timestamp.tv_usec,
                                               monotonicNowNs(), from_kernel);
    if (info_.timestamps.empty()) info_.timestamps = from_kernel ? "monotonic" : "dequeue";
    if (fourcc_ == V4L2_PIX_FMT_MJPEG) return deliverMjpeg(b.index, b.bytesused, view, out);
    return deliverYuyv(b.index, b.bytesused, view, out);
}

ReadResult V4l2Camera::deliverYuyv(std::uint32_t index, std::uint32_t bytesused, FrameView view,
                                   FrameRef& out) {
    const std::size_t need = static_cast<std::size_t>(bytesperline_) * (view.height - 1) +
                             static_cast<std::size_t>(view.width) * 2;
    if (bytesused < need || dev_->length(index) < need) {
        return badFrame(index, "short frame " + std::to_string(view.sequence) + ": " +
                                   std::to_string(bytesused) + " of " + std::to_string(need) +
                                   " bytes");
    }
    view.format = PixelFormat::Yuyv;
    view.plane[0] = dev_->data(index);
    view.stride[0] = static_cast<int>(bytesperline_);
    out = FrameRef(view, dev_, index);
    ++counters_.frames;
    return ReadResult::Ok;
}

ReadResult V4l2Camera::deliverMjpeg(std::uint32_t index, std::uint32_t bytesused, FrameView view,
                                    FrameRef& out) {
    const int slot = decoded_->acquire();
    if (slot < 0) {
        // Every decoded frame is still held downstream: drop this one, as a device would.
        dev_->requeue(index);
        ++counters_.dropped;
        return ReadResult::WouldBlock;
    }
    const std::size_t size = std::min<std::size_t>(bytesused, dev_->length(index));
    FrameView decoded = view;
    const MjpegStatus status =
        decoder_->decode(dev_->data(index), size, decoded_->storage(slot), decoded);
    dev_->requeue(index);  // the JPEG bytes are no longer needed
    if (status == MjpegStatus::Ok &&
        (decoded.width != view.width || decoded.height != view.height)) {
        decoded_->releaseFrame(static_cast<std::uint32_t>(slot));
        ++counters_.bad_frames;
        error_ =
            CameraError{CameraErrorKind::BadFrame,
                        "JPEG frame of " + std::to_string(decoded.width) + "x" +
                            std::to_string(decoded.height) + " in a " + std::to_string(view.width) +
                            "x" + std::to_string(view.height) + " stream"};
        return ReadResult::BadFrame;
    }
    if (status != MjpegStatus::Ok) {
        decoded_->releaseFrame(static_cast<std::uint32_t>(slot));
        if (status == MjpegStatus::Unsupported) {
            // Every frame will be the same: a format problem, not a bad frame.
            state_ = CameraState::Lost;
            error_ = CameraError{CameraErrorKind::BadFormat,
                                 info_.device + ": " + decoder_->lastError()};
            return ReadResult::Lost;
        }
        ++counters_.bad_frames;
        error_ = CameraError{CameraErrorKind::BadFrame, "frame " + std::to_string(view.sequence) +
                                                            ": " + decoder_->lastError()};
        return ReadResult::BadFrame;
    }
    out = decoded_->makeRef(slot, decoded);
    ++counters_.frames;
    return ReadResult::Ok;
}

}  // namespace facebox
