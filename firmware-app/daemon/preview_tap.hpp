// The preview tap for the status page: while wanted, the pipeline thread copies the frame it
// has just processed, at most `max_fps` times a second, into a side buffer (its own scratch
// copy first, then an O(1) swap under the lock: the preview never holds a camera buffer and the
// pipeline never waits on the preview). The preview thread takes the newest copy, waiting on a
// condition variable for it.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <vector>

#include "pipeline/pipeline.hpp"
#include "pipeline/types.hpp"

namespace facebox {

class PreviewTap {
  public:
    explicit PreviewTap(const FrameResult& prototype) : result_(prototype) {}

    // Any thread.
    void setWanted(bool wanted, double max_fps);
    // Consumer: swaps the newest copy into `bytes` (`view` points into it) with its result,
    // waiting up to `timeout`; false if nothing new came (or wake() was called).
    bool take(std::vector<std::uint8_t>& bytes, FrameView& view, FrameResult& result,
              std::chrono::milliseconds timeout);
    void wake();

    // Pipeline thread, per frame: whether this frame should be copied (wanted, and due).
    [[nodiscard]] bool due(std::int64_t now_ns) const {
        return wanted_.load(std::memory_order_relaxed) && now_ns >= next_ns_;
    }
    // Pipeline thread: copies `frame` (into its own scratch, sized once) and publishes it.
    void offer(const FrameView& frame, const FrameResult& result, std::int64_t now_ns);

  private:
    std::atomic<bool> wanted_{false};
    std::atomic<std::int64_t> interval_ns_{66'666'667};
    std::int64_t next_ns_ = 0;              // pipeline thread
    std::vector<std::uint8_t> scratch_;     // pipeline thread
    std::mutex mutex_;
    std::condition_variable cv_;
    std::vector<std::uint8_t> bytes_;
    FrameView view_;
    FrameResult result_;
    bool fresh_ = false;
    bool woken_ = false;
};

}  // namespace facebox
