// A FrameSource behind the Camera interface, paced by a timerfd (see source_camera.hpp).
#include "hal/source_camera.hpp"
#include "hal/clock.hpp"

#include <sys/timerfd.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <ctime>
#include <exception>

namespace facebox {

namespace {

timespec toTimespec(std::int64_t ns) {
    return timespec{static_cast<time_t>(ns / 1'000'000'000LL),
                    static_cast<long>(ns % 1'000'000'000LL)};
}

}  // namespace

SourceCamera::SourceCamera(SourceFactory factory, SourceCameraSettings settings)
    : factory_(std::move(factory)),
      settings_(std::move(settings)),
      slots_(std::make_shared<FrameSlots>(settings_.slots)) {
    info_.backend = settings_.backend;
    info_.device = settings_.source;
    info_.requested_fps = settings_.fps;
    info_.fps = settings_.fps;
}

SourceCamera::~SourceCamera() {
    close();
}

bool SourceCamera::reopenSource(std::string& error) {
    try {
        source_ = factory_();
        return source_ != nullptr;
    } catch (const std::exception& e) {
        error = e.what();
        source_.reset();
        return false;
    }
}

CameraResult SourceCamera::open() {
    if (state_ != CameraState::Absent) return wrongState("open");
    if (!(settings_.fps > 0.0)) {
        return fail(CameraErrorKind::BadFormat, settings_.source + ": fps must be above 0");
    }
    std::string error;
    if (!reopenSource(error)) return fail(CameraErrorKind::NoDevice, error);
    const SourceInfo& s = source_->info();
    if (settings_.width > 0 && (s.width != settings_.width || s.height != settings_.height)) {
        const std::string msg = settings_.source + " is " + std::to_string(s.width) + "x" +
                                std::to_string(s.height) + " but [camera] asks for " +
                                std::to_string(settings_.width) + "x" +
                                std::to_string(settings_.height);
        source_.reset();
        return fail(CameraErrorKind::BadFormat, msg);
    }
    info_.description = s.description;
    info_.width = s.width;
    info_.height = s.height;
    info_.pixel_format = "YUYV";
    info_.timestamps = "pacing timer";
    sequence_offset_ = next_sequence_;
    state_ = CameraState::Opening;
    return CameraResult::success();
}

CameraResult SourceCamera::start() {
    if (state_ != CameraState::Opening) return wrongState("start");
    timer_fd_ = timerfd_create(CLOCK_MONOTONIC, TFD_NONBLOCK | TFD_CLOEXEC);
    if (timer_fd_ < 0)
        return fail(CameraErrorKind::Io, std::string("timerfd: ") + std::strerror(errno));
    period_ns_ = static_cast<std::int64_t>(std::llround(1e9 / settings_.fps));
    epoch_ns_ = monotonicNowNs() + period_ns_;
    ticks_ = 0;
    itimerspec spec{};
    spec.it_value = toTimespec(epoch_ns_);
    spec.it_interval = toTimespec(period_ns_);
    if (timerfd_settime(timer_fd_, TFD_TIMER_ABSTIME, &spec, nullptr) != 0) {
        const int err = errno;
        ::close(timer_fd_);
        timer_fd_ = -1;
        return fail(CameraErrorKind::Io, std::string("timerfd_settime: ") + std::strerror(err));
    }
    state_ = CameraState::Streaming;
    return CameraResult::success();
}

void SourceCamera::stop() {
    if (timer_fd_ >= 0) ::close(timer_fd_);
    timer_fd_ = -1;
    if (state_ == CameraState::Streaming) state_ = CameraState::Opening;
}

void SourceCamera::close() {
    stop();
    source_.reset();
    state_ = CameraState::Absent;
}

int SourceCamera::fd() const {
    return state_ == CameraState::Streaming ? timer_fd_ : -1;
}

ReadResult SourceCamera::lose(CameraErrorKind kind, std::string message) {
    state_ = CameraState::Lost;
    error_ = CameraError{kind, std::move(message)};
    return ReadResult::Lost;
}

ReadResult SourceCamera::nextSourceFrame(FrameView& view) {
    ReadStatus status = source_->read(view);
    if (status == ReadStatus::End || status == ReadStatus::Truncated) {
        // A camera does not end: start the file again, numbering on.
        sequence_offset_ = next_sequence_;
        std::string error;
        if (!reopenSource(error)) return lose(CameraErrorKind::NoDevice, error);
        status = source_->read(view);
        if (status == ReadStatus::End || status == ReadStatus::Truncated) {
            return lose(CameraErrorKind::NoDevice, settings_.source + " has no complete frame");
        }
    }
    if (status == ReadStatus::BadFrame) {
        ++counters_.bad_frames;
        error_ = CameraError{CameraErrorKind::BadFrame, settings_.source + ": undecodable frame"};
        return ReadResult::BadFrame;
    }
    return ReadResult::Ok;
}

ReadResult SourceCamera::read(FrameRef& out) {
    if (state_ == CameraState::Lost) return ReadResult::Lost;
    if (state_ != CameraState::Streaming) return ReadResult::WouldBlock;
    std::uint64_t expirations = 0;
    if (::read(timer_fd_, &expirations, sizeof expirations) != sizeof expirations) {
        return ReadResult::WouldBlock;  // EAGAIN: not due yet
    }
    ticks_ += expirations;
    FrameView view;
    if (const ReadResult r = nextSourceFrame(view); r != ReadResult::Ok) return r;
    const std::uint64_t sequence = sequence_offset_ + view.sequence;
    next_sequence_ = sequence + 1;
    const int slot = slots_->acquire();
    if (slot < 0) {
        ++counters_.dropped;  // every slot still held downstream
        return ReadResult::WouldBlock;
    }
    FrameView copy = copyFrame(view, slots_->storage(slot));
    copy.sequence = sequence;
    copy.timestamp_ns = epoch_ns_ + static_cast<std::int64_t>(ticks_ - 1) * period_ns_;
    out = slots_->makeRef(slot, copy);
    ++counters_.frames;
    return ReadResult::Ok;
}

}  // namespace facebox
