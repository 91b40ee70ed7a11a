// The preview tap (see preview_tap.hpp).
#include "firmware-app/daemon/preview_tap.hpp"

#include "hal/camera.hpp"

namespace facebox {

void PreviewTap::setWanted(bool wanted, double max_fps) {
    if (max_fps > 0) interval_ns_ = static_cast<std::int64_t>(1e9 / max_fps);
    wanted_ = wanted;
}

bool PreviewTap::take(std::vector<std::uint8_t>& bytes, FrameView& view, FrameResult& result,
                      std::chrono::milliseconds timeout) {
    std::unique_lock lock(mutex_);
    if (!cv_.wait_for(lock, timeout, [&] { return fresh_ || woken_; })) return false;
    woken_ = false;
    if (!fresh_) return false;
    bytes.swap(bytes_);
    view = view_;
    result = result_;
    fresh_ = false;
    return true;
}

void PreviewTap::wake() {
    {
        std::lock_guard lock(mutex_);
        woken_ = true;
    }
    cv_.notify_all();
}

void PreviewTap::offer(const FrameView& frame, const FrameResult& result, std::int64_t now_ns) {
    const FrameView copied = copyFrame(frame, scratch_);  // sized once, reused after
    {
        std::lock_guard lock(mutex_);
        bytes_.swap(scratch_);  // O(1); the view follows the buffer
        view_ = copied;
        result_ = result;
        fresh_ = true;
    }
    cv_.notify_one();
    next_ns_ = now_ns + interval_ns_.load(std::memory_order_relaxed);
}

}  // namespace facebox
