// The scripted test camera (see test_camera.hpp).
#include "../support/test_camera.hpp"
#include "hal/clock.hpp"

#include <sys/eventfd.h>
#include <sys/timerfd.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <ctime>

namespace facebox {

namespace {

}  // namespace

TestCamera::TestCamera(TestCameraOptions options)
    : options_(options), slots_(std::make_shared<FrameSlots>(4)) {
    info_.backend = "test";
    info_.device = "test:";
    info_.description = "test camera";
    info_.driver = "test";
    info_.card = "Test Camera";
    info_.requested_fps = options.fps;
}

TestCamera::~TestCamera() {
    close();
}

void TestCamera::signalLocked() {
    if (fd_ < 0 || options_.fps > 0.0) return;
    const std::uint64_t one = 1;
    [[maybe_unused]] const auto n = ::write(fd_, &one, sizeof one);
}

void TestCamera::drainLocked() {
    if (fd_ < 0 || options_.fps > 0.0) return;
    std::uint64_t value = 0;
    [[maybe_unused]] const auto n = ::read(fd_, &value, sizeof value);
}

void TestCamera::queueFrames(int count) {
    std::lock_guard lock(mutex_);
    for (int i = 0; i < count; ++i) queue_.push_back(Item::Frame);
    signalLocked();
}

void TestCamera::queueBadFrame() {
    std::lock_guard lock(mutex_);
    queue_.push_back(Item::Bad);
    signalLocked();
}

void TestCamera::unplug() {
    plugged_.store(false);
    std::lock_guard lock(mutex_);
    signalLocked();  // like POLLERR on a real node: the loop wakes up and reads the loss
}

void TestCamera::replug() {
    plugged_.store(true);
}

void TestCamera::freeze(bool frozen) {
    frozen_.store(frozen);
}

void TestCamera::failOpen(std::optional<CameraError> error) {
    std::lock_guard lock(mutex_);
    open_error_ = std::move(error);
}

CameraResult TestCamera::open() {
    if (state_ != CameraState::Absent) return wrongState("open");
    if (!plugged_.load()) return fail(CameraErrorKind::NoDevice, "test camera is unplugged");
    {
        std::lock_guard lock(mutex_);
        if (open_error_) {
            error_ = open_error_;
            return CameraResult{open_error_};
        }
    }
    ++opens_;
    info_.width = options_.width;
    info_.height = options_.height;
    info_.fps = options_.fps;
    info_.pixel_format = "YUYV";
    info_.timestamps = "dequeue";
    state_ = CameraState::Opening;
    return CameraResult::success();
}

CameraResult TestCamera::start() {
    if (state_ != CameraState::Opening) return wrongState("start");
    std::lock_guard lock(mutex_);
    if (options_.fps > 0.0) {
        fd_ = timerfd_create(CLOCK_MONOTONIC, TFD_NONBLOCK | TFD_CLOEXEC);
        const auto period = static_cast<std::int64_t>(std::llround(1e9 / options_.fps));
        itimerspec spec{};
        spec.it_value = {static_cast<time_t>(period / 1'000'000'000),
                         static_cast<long>(period % 1'000'000'000)};
        spec.it_interval = spec.it_value;
        if (fd_ >= 0) timerfd_settime(fd_, 0, &spec, nullptr);
    } else {
        fd_ = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
        if (!queue_.empty()) signalLocked();
    }
    if (fd_ < 0) {
        return fail(CameraErrorKind::Io, std::string("test camera fd: ") + std::strerror(errno));
    }
    state_ = CameraState::Streaming;
    return CameraResult::success();
}

void TestCamera::stop() {
    std::lock_guard lock(mutex_);
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
    if (state_ == CameraState::Streaming) state_ = CameraState::Opening;
}

void TestCamera::close() {
    stop();
    state_ = CameraState::Absent;
}

int TestCamera::fd() const {
    std::lock_guard lock(mutex_);
    return state_ == CameraState::Streaming ? fd_ : -1;
}

ReadResult TestCamera::produce(FrameRef& out) {
    const int slot = slots_->acquire();
    if (slot < 0) {
        ++counters_.dropped;
        return ReadResult::WouldBlock;
    }
    std::vector<std::uint8_t>& storage = slots_->storage(slot);
    const std::size_t bytes = frameBytes(PixelFormat::Yuyv, options_.width, options_.height);
    if (storage.size() != bytes) storage.resize(bytes);
    if (options_.render) {
        options_.render(sequence_, std::span<std::uint8_t>(storage.data(), bytes));
    } else {
        // Y carries the sequence number so tests can tell frames apart; chroma is neutral.
        for (std::size_t i = 0; i < bytes; i += 2) {
            storage[i] = static_cast<std::uint8_t>(sequence_ & 0xFF);
            storage[i + 1] = 128;
        }
    }
    FrameView v;
    v.format = PixelFormat::Yuyv;
    v.width = options_.width;
    v.height = options_.height;
    v.plane[0] = storage.data();
    v.stride[0] = options_.width * 2;
    v.sequence = sequence_++;
    v.timestamp_ns = monotonicNowNs();
    out = slots_->makeRef(slot, v);
    ++counters_.frames;
    return ReadResult::Ok;
}

ReadResult TestCamera::read(FrameRef& out) {
    if (state_ == CameraState::Lost) return ReadResult::Lost;
    if (state_ != CameraState::Streaming) return ReadResult::WouldBlock;
    if (!plugged_.load()) {
        state_ = CameraState::Lost;
        error_ = CameraError{CameraErrorKind::NoDevice, "test camera unplugged (ENODEV)"};
        return ReadResult::Lost;
    }
    Item item = Item::Frame;
    {
        std::lock_guard lock(mutex_);
        if (options_.fps > 0.0) {
            std::uint64_t expirations = 0;
            if (::read(fd_, &expirations, sizeof expirations) != sizeof expirations) {
                return ReadResult::WouldBlock;
            }
            if (!queue_.empty()) {
                item = queue_.front();
                queue_.pop_front();
            }
        } else {
            if (queue_.empty()) {
                drainLocked();
                return ReadResult::WouldBlock;
            }
            item = queue_.front();
            queue_.pop_front();
            if (queue_.empty()) drainLocked();
        }
    }
    if (frozen_.load()) return ReadResult::WouldBlock;
    if (item == Item::Bad) {
        ++counters_.bad_frames;
        error_ = CameraError{CameraErrorKind::BadFrame, "scripted bad frame"};
        return ReadResult::BadFrame;
    }
    return produce(out);
}

}  // namespace facebox
