// The box's timecode (issue 14, docs/TIMECODE.md): a capture timestamp (CLOCK_MONOTONIC ns,
// hal/clock.hpp) mapped to the local time of day and then to a Timecode at [timecode] rate
// (pipeline/timecode.hpp), so boxes whose real-time clocks chrony/NTP or linuxptp discipline
// agree on it. With [timecode] source = "ltc", the time of day comes from LTC audio
// (hal/ltc_input.hpp) while it is locked, and from the clock meanwhile.
//
// Two costs kept apart: refresh() samples the monotonic -> real-time offset (the tightest of a
// few MONOTONIC/REALTIME/MONOTONIC brackets), the zone's UTC offset (localtime_r's tm_gmtoff,
// once a minute) and adjtimex(2)'s sync state; it runs about once a second on the clock's own
// thread ("fb-clock"). stamp(), per frame on the pipeline thread, is arithmetic on atomics:
// no allocation, no lock, no system call.
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include "hal/ltc_input.hpp"
#include "pipeline/timecode.hpp"

namespace facebox {

// adjtimex(2) as read (modes = 0, needs no privilege).
struct ClockSync {
    bool known = false;         // adjtimex answered
    bool synchronised = false;  // !STA_UNSYNC and the state is not TIME_ERROR
    double est_error_us = 0.0;  // timex.esterror
    double max_error_us = 0.0;  // timex.maxerror
};

struct TimecodeStatus {
    int rate = 30;
    std::string source = "clock";        // as configured: "clock" | "ltc"
    std::string using_source = "clock";  // what the latest frame's timecode came from
    Timecode current;                    // now, from the same mapping as the frames
    ClockSync clock;
    bool ltc_enabled = false;  // source = "ltc"
    LtcStatus ltc;
    bool ltc_locked = false;              // an LTC frame started less than 1 s ago
    std::optional<double> ltc_offset_ms;  // LTC time of day - the real-time clock's, when locked
    std::string warning;                  // "" when nothing to warn about
};

// Where the time comes from. Each empty member means the real thing.
struct TimecodeClockSources {
    std::function<std::int64_t()> monotonic;  // CLOCK_MONOTONIC ns
    std::function<std::int64_t()> realtime;   // CLOCK_REALTIME ns since the epoch
    // The local zone's offset from UTC at a real-time instant (seconds since the epoch), in
    // seconds east of Greenwich (tm_gmtoff).
    std::function<long(std::int64_t epoch_s)> utc_offset_s;
    std::function<ClockSync()> sync;  // adjtimex(2)
};

class TimecodeClock {
  public:
    TimecodeClock(int rate, TimecodeClockSources sources = {});
    ~TimecodeClock();
    TimecodeClock(const TimecodeClock&) = delete;
    TimecodeClock& operator=(const TimecodeClock&) = delete;

    // Use LTC while it is locked (not owned; must outlive the clock's users).
    void setLtc(const LtcReference* ltc) { ltc_ = ltc; }

    // Samples the offsets and the sync state (the zone only when a minute has passed since it
    // was last read, or `force_zone`). Called by the thread, or by tests directly.
    void refresh(bool force_zone = false);
    // The refresh thread: refresh() about once a second until stop().
    void start();
    void stop();

    // Per frame: the timecode of a capture timestamp. Allocation-free, lock-free.
    [[nodiscard]] Timecode stamp(std::int64_t monotonic_ns) const;
    // Local time of day (ns after midnight, not wrapped) of a monotonic instant, from the clock.
    [[nodiscard]] std::int64_t clockTimeOfDayNs(std::int64_t monotonic_ns) const {
        return monotonic_ns + local_offset_ns_.load(std::memory_order_relaxed);
    }
    [[nodiscard]] bool usingLtcAt(std::int64_t monotonic_ns) const {
        return ltc_ != nullptr && ltc_->lockedAt(monotonic_ns);
    }
    // Local time of day minus CLOCK_MONOTONIC (real-time offset + zone offset).
    [[nodiscard]] std::int64_t localOffsetNs() const {
        return local_offset_ns_.load(std::memory_order_relaxed);
    }
    // The tightest bracket of the last refresh (ns): how well the offset is known.
    [[nodiscard]] std::int64_t bracketNs() const {
        return bracket_ns_.load(std::memory_order_relaxed);
    }

    [[nodiscard]] ClockSync sync() const;
    // Everything the status page shows, now. `ltc`: the LTC input when source = "ltc".
    [[nodiscard]] TimecodeStatus status(const LtcInput* ltc) const;
    [[nodiscard]] int rate() const { return rate_; }
    [[nodiscard]] std::int64_t monotonicNow() const;

  private:
    int rate_;
    TimecodeClockSources sources_;
    const LtcReference* ltc_ = nullptr;
    std::atomic<std::int64_t> local_offset_ns_{0};
    std::atomic<std::int64_t> bracket_ns_{0};
    // Refresh state (the refreshing thread's).
    long zone_offset_s_ = 0;
    std::int64_t zone_read_at_ns_ = INT64_MIN;
    bool warned_unsynced_ = false;
    mutable std::mutex sync_mutex_;
    ClockSync sync_;

    std::mutex thread_mutex_;
    std::condition_variable wake_;
    bool stopping_ = false;
    std::thread thread_;
};

// The real sources: clock_gettime, localtime_r, ntp_adjtime.
ClockSync readAdjtimex();
long localUtcOffsetS(std::int64_t epoch_s);

}  // namespace facebox
