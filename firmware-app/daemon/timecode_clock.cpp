// The timecode clock (see timecode_clock.hpp, docs/TIMECODE.md).
#include "firmware-app/daemon/timecode_clock.hpp"

#include <pthread.h>
#include <spdlog/spdlog.h>
#include <sys/timex.h>
#include <time.h>

#include <chrono>

#include "hal/clock.hpp"

namespace facebox {
namespace {

constexpr std::int64_t kNsPerS = 1'000'000'000LL;
constexpr std::int64_t kZoneEveryNs = 60 * kNsPerS;
constexpr int kBrackets = 5;  // MONOTONIC/REALTIME/MONOTONIC reads per refresh; the tightest wins

std::int64_t realtimeNowNs() {
    timespec ts{};
    clock_gettime(CLOCK_REALTIME, &ts);
    return static_cast<std::int64_t>(ts.tv_sec) * kNsPerS + ts.tv_nsec;
}

}  // namespace

ClockSync readAdjtimex() {
    timex tx{};  // modes 0: read only, no privilege needed
    const int state = ntp_adjtime(&tx);
    ClockSync s;
    if (state < 0) return s;
    s.known = true;
    s.synchronised = (tx.status & STA_UNSYNC) == 0 && state != TIME_ERROR;
    s.est_error_us = static_cast<double>(tx.esterror);
    s.max_error_us = static_cast<double>(tx.maxerror);
    return s;
}

long localUtcOffsetS(std::int64_t epoch_s) {
    const auto t = static_cast<time_t>(epoch_s);
    tm local{};
    if (localtime_r(&t, &local) == nullptr) return 0;
    return local.tm_gmtoff;
}

TimecodeClock::TimecodeClock(int rate, TimecodeClockSources sources)
    : rate_(isTimecodeRate(rate) ? rate : 30), sources_(std::move(sources)) {
    if (!sources_.monotonic) sources_.monotonic = monotonicNowNs;
    if (!sources_.realtime) sources_.realtime = realtimeNowNs;
    if (!sources_.utc_offset_s) sources_.utc_offset_s = localUtcOffsetS;
    if (!sources_.sync) sources_.sync = readAdjtimex;
    refresh(true);  // frames stamped before the thread's first pass get a real offset too
}

TimecodeClock::~TimecodeClock() {
    stop();
}

std::int64_t TimecodeClock::monotonicNow() const {
    return sources_.monotonic();
}

void TimecodeClock::refresh(bool force_zone) {
    // The offset real - monotonic at the middle of the narrowest bracket: a preemption between
    // the reads widens that bracket, and a wider one is not kept.
    std::int64_t best_width = INT64_MAX;
    std::int64_t best_offset = 0;
    std::int64_t real_ns = 0;
    std::int64_t mono_ns = 0;
    for (int i = 0; i < kBrackets; ++i) {
        const std::int64_t m1 = sources_.monotonic();
        const std::int64_t r = sources_.realtime();
        const std::int64_t m2 = sources_.monotonic();
        if (m2 - m1 < best_width) {
            best_width = m2 - m1;
            best_offset = r - (m1 + (m2 - m1) / 2);
            real_ns = r;
            mono_ns = m2;
        }
    }
    if (force_zone || zone_read_at_ns_ == INT64_MIN || mono_ns - zone_read_at_ns_ >= kZoneEveryNs) {
        const std::int64_t epoch_s = real_ns >= 0 ? real_ns / kNsPerS : (real_ns + 1) / kNsPerS - 1;
        zone_offset_s_ = sources_.utc_offset_s(epoch_s);
        zone_read_at_ns_ = mono_ns;
    }
    local_offset_ns_.store(best_offset + static_cast<std::int64_t>(zone_offset_s_) * kNsPerS,
                           std::memory_order_relaxed);
    bracket_ns_.store(best_width, std::memory_order_relaxed);

    const ClockSync s = sources_.sync();
    if (!s.synchronised && !warned_unsynced_) {
        spdlog::warn(
            "timecode: the system clock is not synchronised (adjtimex{}): timecode from it "
            "will not agree with other devices; run chrony/NTP or linuxptp",
            s.known ? ", est. error " + std::to_string(static_cast<long>(s.est_error_us)) + " us"
                    : " failed");
        warned_unsynced_ = true;
    } else if (s.synchronised && warned_unsynced_) {
        spdlog::info("timecode: the system clock is synchronised (est. error {} us)",
                     static_cast<long>(s.est_error_us));
        warned_unsynced_ = false;
    }
    std::lock_guard lock(sync_mutex_);
    sync_ = s;
}

ClockSync TimecodeClock::sync() const {
    std::lock_guard lock(sync_mutex_);
    return sync_;
}

void TimecodeClock::start() {
    if (thread_.joinable()) return;
    {
        std::lock_guard lock(thread_mutex_);
        stopping_ = false;
    }
    thread_ = std::thread([this] {
        pthread_setname_np(pthread_self(), "fb-clock");
        std::unique_lock lock(thread_mutex_);
        while (!stopping_) {
            if (wake_.wait_for(lock, std::chrono::seconds(1), [this] { return stopping_; })) break;
            lock.unlock();
            refresh();
            lock.lock();
        }
    });
}

void TimecodeClock::stop() {
    {
        std::lock_guard lock(thread_mutex_);
        stopping_ = true;
    }
    wake_.notify_all();
    if (thread_.joinable()) thread_.join();
}

TimecodeStatus TimecodeClock::status(const LtcInput* ltc) const {
    TimecodeStatus s;
    const std::int64_t now = monotonicNow();
    s.rate = rate_;
    s.source = ltc != nullptr ? "ltc" : "clock";
    s.current = stamp(now);
    s.using_source = usingLtcAt(now) ? "ltc" : "clock";
    s.clock = sync();
    std::string warning;
    if (!s.clock.synchronised) {
        warning = s.clock.known ? "the system clock is not synchronised (adjtimex): timecode "
                                  "will not agree with other devices; run chrony/NTP or linuxptp"
                                : "the system clock's state is unknown (adjtimex failed)";
    }
    if (ltc != nullptr) {
        s.ltc_enabled = true;
        s.ltc = ltc->status();
        s.ltc_locked = ltc->reference().lockedAt(now);
        if (s.ltc_locked) {
            s.ltc_offset_ms = static_cast<double>(wrapDayDifferenceNs(ltc->reference().offsetNs() -
                                                                      localOffsetNs())) *
                              1e-6;
        } else {
            std::string why = s.ltc.frames == 0 ? "no LTC decoded on " + s.ltc.device
                                                : "LTC lost on " + s.ltc.device;
            if (!s.ltc.error.empty()) why += " (" + s.ltc.error + ")";
            warning += (warning.empty() ? "" : "; ") + why + ": timecode from the clock meanwhile";
        }
    }
    s.warning = std::move(warning);
    return s;
}

Timecode TimecodeClock::stamp(std::int64_t monotonic_ns) const {
    const std::int64_t offset = usingLtcAt(monotonic_ns)
                                    ? ltc_->offsetNs()
                                    : local_offset_ns_.load(std::memory_order_relaxed);
    return timecodeOfDay(monotonic_ns + offset, rate_);
}

}  // namespace facebox
