// How data crosses threads in the daemon (docs/ARCHITECTURE.md): two small primitives, both
// allocation-free once built, both bounded, neither ever makes a producer wait for a consumer.
//
//   LatestMailbox<T>   one slot, latest wins: the camera thread puts each new frame in; a frame
//                      the pipeline has not taken yet is replaced (and counted as dropped). The
//                      pipeline always works on the newest frame, never on a backlog.
//   DropOldestQueue<T> a ring of `capacity` preallocated items for one consumer (a take
//                      writer, the network loop): push() copies into the next slot; when the
//                      ring is full the oldest item is overwritten and counted as dropped.
//                      pop() swaps the item out, so the consumer's buffer goes back into the
//                      ring and no vector ever reallocates (T's copy-assignment must reuse
//                      capacity, as std::vector's does for equal sizes). A consumer with
//                      an event loop of its own (the network) waits on an eventfd instead of
//                      in pop(): setNotifyFd() makes every push() also add 1 to it.
//
// Producers hold the mutex only to move or copy one item; a consumer holds it only to swap
// one out. That short critical section is the only contact between the threads: a consumer
// stuck in a write() or an fsync() holds no lock, so it delays nobody but itself.
// Written by hand: std has no bounded drop-oldest queue, and Boost.Lockfree's spsc_queue
// refuses to push when full instead of overwriting.
#pragma once

#include <unistd.h>

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <optional>
#include <utility>
#include <vector>

namespace facebox {

template <class T>
class LatestMailbox {
  public:
    // Puts `value` in, replacing (and destroying, outside the lock) a value not yet taken.
    void put(T&& value) {
        std::optional<T> replaced;
        {
            std::lock_guard lock(mutex_);
            if (closed_) return;
            if (slot_) {
                replaced.emplace(std::move(*slot_));
                ++replaced_;
            }
            slot_.emplace(std::move(value));
            ++put_;
        }
        ready_.notify_one();
    }

    // Waits up to `timeout` for a value; false on timeout or once closed.
    bool take(T& out, std::chrono::milliseconds timeout) {
        std::unique_lock lock(mutex_);
        if (!ready_.wait_for(lock, timeout, [&] { return slot_.has_value() || closed_; })) {
            return false;
        }
        if (!slot_) return false;
        out = std::move(*slot_);
        slot_.reset();
        return true;
    }

    // Drops a value not yet taken (a camera that was lost: its frame must not linger).
    void clear() {
        std::optional<T> dropped;
        std::lock_guard lock(mutex_);
        if (slot_) dropped.emplace(std::move(*slot_));
        slot_.reset();
    }

    // Wakes the taker; later puts are ignored.
    void close() {
        {
            std::lock_guard lock(mutex_);
            closed_ = true;
        }
        ready_.notify_all();
    }

    // Values put in, and values replaced before they were taken.
    [[nodiscard]] std::uint64_t puts() const {
        std::lock_guard lock(mutex_);
        return put_;
    }
    [[nodiscard]] std::uint64_t replaced() const {
        std::lock_guard lock(mutex_);
        return replaced_;
    }

  private:
    mutable std::mutex mutex_;
    std::condition_variable ready_;
    std::optional<T> slot_;
    std::uint64_t put_ = 0;
    std::uint64_t replaced_ = 0;
    bool closed_ = false;
};

template <class T>
class DropOldestQueue {
  public:
    // `prototype` sizes every slot (e.g. a FrameResult from Pipeline::makeResult()).
    DropOldestQueue(std::size_t capacity, const T& prototype)
        : ring_(capacity == 0 ? 1 : capacity, prototype) {}

    // Copies `value` into the ring; overwrites the oldest item when full. Never waits for the
    // consumer beyond the copy itself.
    void push(const T& value) {
        {
            std::lock_guard lock(mutex_);
            if (closed_) return;
            if (size_ == ring_.size()) {
                head_ = (head_ + 1) % ring_.size();  // the oldest is overwritten
                --size_;
                ++dropped_;
            }
            ring_[(head_ + size_) % ring_.size()] = value;
            ++size_;
            ++pushed_;
        }
        ready_.notify_one();
        if (notify_fd_ >= 0) {
            const std::uint64_t one = 1;
            [[maybe_unused]] const ssize_t n = ::write(notify_fd_, &one, sizeof one);
        }
    }

    // An eventfd (owned by the consumer) that each push() signals; set before the producer
    // starts, -1 for none.
    void setNotifyFd(int fd) { notify_fd_ = fd; }

    // Waits up to `timeout` for an item and swaps it into `out`. False on timeout, or when
    // closed and empty (items pushed before close() are still handed out: a take is flushed
    // to its last frame on shutdown).
    bool pop(T& out, std::chrono::milliseconds timeout) {
        std::unique_lock lock(mutex_);
        if (!ready_.wait_for(lock, timeout, [&] { return size_ > 0 || closed_; })) return false;
        if (size_ == 0) return false;
        using std::swap;
        swap(out, ring_[head_]);
        head_ = (head_ + 1) % ring_.size();
        --size_;
        return true;
    }

    void close() {
        {
            std::lock_guard lock(mutex_);
            closed_ = true;
        }
        ready_.notify_all();
    }

    [[nodiscard]] bool closed() const {
        std::lock_guard lock(mutex_);
        return closed_;
    }
    [[nodiscard]] std::size_t size() const {
        std::lock_guard lock(mutex_);
        return size_;
    }
    [[nodiscard]] std::size_t capacity() const { return ring_.size(); }
    [[nodiscard]] std::uint64_t pushed() const {
        std::lock_guard lock(mutex_);
        return pushed_;
    }
    [[nodiscard]] std::uint64_t dropped() const {
        std::lock_guard lock(mutex_);
        return dropped_;
    }

  private:
    mutable std::mutex mutex_;
    std::condition_variable ready_;
    std::vector<T> ring_;
    std::size_t head_ = 0;
    std::size_t size_ = 0;
    std::uint64_t pushed_ = 0;
    std::uint64_t dropped_ = 0;
    bool closed_ = false;
    int notify_fd_ = -1;
};

}  // namespace facebox
