// The camera state machine: retries, frame timeouts, status (see camera_manager.hpp).
#include "hal/camera_manager.hpp"
#include "hal/clock.hpp"

#include <sys/eventfd.h>
#include <unistd.h>

#include <algorithm>
#include <ctime>

namespace facebox {

namespace {

constexpr std::int64_t kMs = 1'000'000;

}  // namespace

CameraManager::CameraManager(const CameraFactory& factory, CameraManagerOptions options)
    : options_(std::move(options)), camera_(factory()) {
    if (!options_.clock) options_.clock = monotonicNowNs;
    wake_fd_ = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
    next_retry_ns_ = now();  // first attempt at the first tick
    std::lock_guard lock(status_mutex_);
    status_.state_since_ns = next_retry_ns_;
    status_.info = camera_->info();
}

CameraManager::~CameraManager() {
    if (camera_) camera_->close();
    if (wake_fd_ >= 0) ::close(wake_fd_);
}

std::int64_t CameraManager::now() const {
    return options_.clock();
}

void CameraManager::setState(CameraState state, std::optional<CameraError> error,
                             std::int64_t now) {
    std::lock_guard lock(status_mutex_);
    if (state != status_.state) status_.state_since_ns = now;
    state_ = state;
    status_.state = state;
    status_.streaming = state == CameraState::Streaming;
    if (error) {
        status_.error = error;
        status_.error_text = describe(*error);
    } else if (state == CameraState::Streaming) {
        status_.error.reset();
        status_.error_text.clear();
    }
    if (state == CameraState::Streaming) status_.info = camera_->info();
}

void CameraManager::syncCounters() {
    const CameraCounters& c = camera_->counters();
    std::lock_guard lock(status_mutex_);
    status_.frames = c.frames;
    status_.bad_frames = c.bad_frames;
    status_.dropped = c.dropped;
    status_.last_frame_ns = last_frame_ns_;
    // What a camera learns from its first frames (timestamp source, a measured rate); the
    // comparison keeps this allocation-free once known.
    const CameraInfo& info = camera_->info();
    if (status_.info.timestamps != info.timestamps) status_.info.timestamps = info.timestamps;
    if (info.fps > 0.0) status_.info.fps = info.fps;
}

void CameraManager::attempt(std::int64_t now) {
    next_retry_ns_ = now + options_.retry_interval_ms * kMs;
    {
        std::lock_guard lock(status_mutex_);
        ++status_.open_attempts;
    }
    if (camera_->state() != CameraState::Absent) camera_->close();
    CameraResult r = camera_->open();
    if (r) r = camera_->start();
    if (!r) {
        camera_->close();
        const CameraState next =
            r.error->kind == CameraErrorKind::NoDevice ? CameraState::Absent : CameraState::Opening;
        setState(next, r.error, now);
        return;
    }
    // The frame timeout runs from the start of streaming: the clock is read again, since an
    // open can take longer than the timeout itself (the demo camera builds its scene there,
    // seconds under emulation) and would otherwise time out before its first frame was due.
    const std::int64_t streaming_since = CameraManager::now();
    last_frame_ns_ = streaming_since;
    setState(CameraState::Streaming, std::nullopt, streaming_since);
}

void CameraManager::loseCamera(const CameraError& error, std::int64_t now) {
    camera_->close();
    next_retry_ns_ = now + options_.retry_interval_ms * kMs;
    {
        std::lock_guard lock(status_mutex_);
        ++status_.losses;
        if (error.kind == CameraErrorKind::Timeout) ++status_.timeouts;
    }
    setState(CameraState::Lost, error, now);
}

void CameraManager::tick() {
    if (wake_fd_ >= 0) {
        std::uint64_t value = 0;
        [[maybe_unused]] const auto n = ::read(wake_fd_, &value, sizeof value);
    }
    const std::int64_t t = now();
    if (state_ == CameraState::Streaming) {
        const std::int64_t silent = t - last_frame_ns_;
        if (silent >= options_.frame_timeout_ms * kMs) {
            loseCamera(CameraError{CameraErrorKind::Timeout,
                                   "no frame from " + camera_->info().device + " for " +
                                       std::to_string(silent / kMs) + " ms"},
                       t);
            // Closed now, reopened at the next retry: a reset in between sees no open fd.
            if (options_.on_timeout) options_.on_timeout(status());
        }
        poked_.store(false);
        return;
    }
    if (poked_.exchange(false) || t >= next_retry_ns_) attempt(t);
}

int CameraManager::frameFd() const {
    return state_ == CameraState::Streaming ? camera_->fd() : -1;
}

int CameraManager::timeoutMs() const {
    const std::int64_t deadline = state_ == CameraState::Streaming
                                      ? last_frame_ns_ + options_.frame_timeout_ms * kMs
                                      : next_retry_ns_;
    const std::int64_t left = deadline - now();
    if (left <= 0) return 0;
    return static_cast<int>(std::min<std::int64_t>((left + kMs - 1) / kMs, 60'000));
}

ReadResult CameraManager::read(FrameRef& out) {
    if (state_ != CameraState::Streaming) return ReadResult::WouldBlock;
    const ReadResult r = camera_->read(out);
    switch (r) {
        case ReadResult::Ok:
            last_frame_ns_ = now();
            syncCounters();
            break;
        case ReadResult::BadFrame:
            // A bad frame is still a sign of life, but not a frame: the timeout keeps running,
            // so a camera sending only garbage is reopened.
            syncCounters();
            break;
        case ReadResult::Lost:
            syncCounters();
            loseCamera(
                camera_->lastError().value_or(CameraError{CameraErrorKind::Io, "camera lost"}),
                now());
            break;
        case ReadResult::WouldBlock:
            break;
    }
    return r;
}

void CameraManager::poke() {
    poked_.store(true);
    if (wake_fd_ >= 0) {
        const std::uint64_t one = 1;
        [[maybe_unused]] const auto n = ::write(wake_fd_, &one, sizeof one);
    }
}

CameraStatus CameraManager::status() const {
    std::lock_guard lock(status_mutex_);
    return status_;
}

}  // namespace facebox
