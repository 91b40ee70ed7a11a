// File descriptors as objects (after libcamera's UniqueFD): a UniqueFd closes what it owns
// when it goes, moves and never copies, so no path forgets a close(). EventFd is the one
// wake-up every poll loop of the box uses (camera manager, buttons, libcamera completions,
// the daemon's threads, the network's frame queue): signal() from any thread, drain() by the
// thread that polls fd().
#pragma once

#include <sys/eventfd.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <cstring>
#include <string>
#include <utility>

#include "pipeline/error.hpp"

namespace facebox {

class UniqueFd {
  public:
    UniqueFd() = default;
    explicit UniqueFd(int fd) : fd_(fd) {}
    ~UniqueFd() { reset(); }
    UniqueFd(UniqueFd&& other) noexcept : fd_(other.release()) {}
    UniqueFd& operator=(UniqueFd&& other) noexcept {
        if (this != &other) reset(other.release());
        return *this;
    }
    UniqueFd(const UniqueFd&) = delete;
    UniqueFd& operator=(const UniqueFd&) = delete;

    [[nodiscard]] int get() const { return fd_; }
    [[nodiscard]] bool valid() const { return fd_ >= 0; }
    explicit operator bool() const { return valid(); }
    // Gives the descriptor up without closing it.
    int release() { return std::exchange(fd_, -1); }
    void reset(int fd = -1) {
        if (fd_ >= 0) ::close(fd_);
        fd_ = fd;
    }

  private:
    int fd_ = -1;
};

class EventFd {
  public:
    // Non-blocking, close-on-exec. Throws facebox::Error when the kernel has none to give.
    EventFd() : fd_(::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC)) {
        if (!fd_) throw Error(std::string("eventfd: ") + std::strerror(errno));
    }
    [[nodiscard]] int fd() const { return fd_.get(); }
    // Makes fd() readable (a counter at its maximum, never reached here, still is).
    void signal() const {
        const std::uint64_t one = 1;
        [[maybe_unused]] const ssize_t n = ::write(fd_.get(), &one, sizeof one);
    }
    // Clears it; returns how many signals it had gathered.
    std::uint64_t drain() const {
        std::uint64_t value = 0;
        return ::read(fd_.get(), &value, sizeof value) == sizeof value ? value : 0;
    }

  private:
    UniqueFd fd_;
};

}  // namespace facebox
