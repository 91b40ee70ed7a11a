// The timecode clock (firmware-app/daemon/timecode_clock.hpp): the mapping with injected clocks
// (tightest bracket, zone once a minute, LTC while locked), then against the machine's real
// CLOCK_REALTIME, localtime_r and adjtimex(2).
#include "firmware-app/daemon/timecode_clock.hpp"

#include <gtest/gtest.h>
#include <sys/timex.h>
#include <time.h>

#include <deque>

#include "hal/clock.hpp"

namespace facebox {
namespace {

constexpr std::int64_t kS = 1'000'000'000LL;
// 2026-12-24 09:30:00 UTC.
constexpr std::int64_t kEpoch = 1'798'104'600LL * kS;

struct FakeClocks {
    std::int64_t mono = 50 * kS;
    std::int64_t real_minus_mono = kEpoch - 50 * kS;
    long zone = 3600;  // UTC+1
    int zone_reads = 0;
    ClockSync sync{true, true, 250.0, 1500.0};

    TimecodeClockSources sources() {
        return {[this] { return mono; }, [this] { return mono + real_minus_mono; },
                [this](std::int64_t) {
                    ++zone_reads;
                    return zone;
                },
                [this] { return sync; }};
    }
};

TEST(TimecodeClock, CaptureTimeToLocalTimeOfDay) {
    FakeClocks f;
    TimecodeClock clock(25, f.sources());
    // A frame captured 2.5 s + 3.5 frames after "now": 10:30:02 local, frame 3, half-way.
    const Timecode tc = clock.stamp(f.mono + 2 * kS + 500'000'000 + 140'000'000);
    EXPECT_EQ(formatTimecode(tc), "10:30:02:16");
    EXPECT_NEAR(tc.subframe, 0.0F, 1e-4F);
    const Timecode tc2 = clock.stamp(f.mono + 20'000'000);  // half a 25 fps frame
    EXPECT_EQ(formatTimecode(tc2), "10:30:00:00");
    EXPECT_NEAR(tc2.subframe, 0.5F, 1e-4F);
    EXPECT_EQ(tc2.rate, 25);
    // A clock step (NTP's first sync, a date command) reaches the frames at the next refresh.
    f.real_minus_mono += 7 * kS;
    EXPECT_EQ(formatTimecode(clock.stamp(f.mono)), "10:30:00:00");
    clock.refresh();
    EXPECT_EQ(formatTimecode(clock.stamp(f.mono)), "10:30:07:00");
}

TEST(TimecodeClock, RatesAndMidnight) {
    FakeClocks f;
    f.zone = 0;
    // 23:59:59.99 UTC.
    f.real_minus_mono = (kEpoch / kNsPerDay + 1) * kNsPerDay - 10'000'000 - f.mono;
    for (const int rate : {24, 25, 30, 50, 60}) {
        TimecodeClock clock(rate, f.sources());
        const Timecode before = clock.stamp(f.mono);
        EXPECT_EQ(before.hours, 23);
        EXPECT_EQ(before.frames, rate - 1) << rate;
        const Timecode after = clock.stamp(f.mono + 20'000'000);
        EXPECT_EQ(formatTimecode(after), "00:00:00:00") << rate;
    }
}

// The offset comes from the narrowest MONOTONIC/REALTIME/MONOTONIC bracket: a read the
// scheduler delayed (a wide bracket) does not move it.
TEST(TimecodeClock, NarrowBracketDecides) {
    // Five brackets: widths 5 ms, 400 ns, 1 us, 2 ms, 3 ms; their real - mono says -4 ms, 0, ...
    std::deque<std::int64_t> mono = {0,          5'000'000,  10'000'000, 10'000'400, 20'000'000,
                                     20'001'000, 30'000'000, 32'000'000, 40'000'000, 43'000'000};
    std::deque<std::int64_t> real = {kEpoch + 0, kEpoch + 10'000'200, kEpoch + 20'000'700,
                                     kEpoch + 31'000'000 + 900'000, kEpoch + 41'500'000 - 600'000};
    TimecodeClockSources s;
    s.monotonic = [&] {
        const std::int64_t v = mono.front();
        mono.pop_front();
        return v;
    };
    s.realtime = [&] {
        const std::int64_t v = real.front();
        real.pop_front();
        return v;
    };
    s.utc_offset_s = [](std::int64_t) { return 0L; };
    s.sync = [] { return ClockSync{true, true, 0, 0}; };
    TimecodeClock clock(30, s);
    EXPECT_EQ(clock.bracketNs(), 400);
    EXPECT_EQ(clock.localOffsetNs(), kEpoch);  // real - mid(mono) of the 400 ns bracket
}

TEST(TimecodeClock, ZoneReadOnceAMinute) {
    FakeClocks f;
    TimecodeClock clock(30, f.sources());
    EXPECT_EQ(f.zone_reads, 1);
    for (int s = 1; s <= 130; ++s) {
        f.mono += kS;
        clock.refresh();
    }
    EXPECT_EQ(f.zone_reads, 3) << "at start, after 60 s, after 120 s";
    // Summer time: the new offset is in the frames within a minute.
    f.zone = 7200;
    for (int s = 0; s < 60; ++s) {
        f.mono += kS;
        clock.refresh();
    }
    EXPECT_EQ(clock.stamp(f.mono).hours, 11);
}

TEST(TimecodeClock, LtcWhileLockedThenTheClock) {
    FakeClocks f;
    TimecodeClock clock(25, f.sources());
    LtcReference ltc;
    clock.setLtc(&ltc);
    EXPECT_EQ(formatTimecode(clock.stamp(f.mono)), "10:30:00:00") << "no LTC yet: the clock";
    // LTC says 01:00:00:00 at monotonic f.mono (a frame started then).
    ltc.publish(3600 * kS - f.mono, f.mono);
    EXPECT_EQ(formatTimecode(clock.stamp(f.mono + 80'000'000)), "01:00:00:02");
    EXPECT_TRUE(clock.usingLtcAt(f.mono + 999'000'000));
    const TimecodeStatus st = clock.status(nullptr);
    EXPECT_EQ(st.source, "clock");
    // A second without a frame: lost, the clock again.
    EXPECT_FALSE(clock.usingLtcAt(f.mono + kS));
    EXPECT_EQ(formatTimecode(clock.stamp(f.mono + kS)), "10:30:01:00");
}

TEST(TimecodeClock, StatusSaysWhetherTheClockIsSynchronised) {
    FakeClocks f;
    {
        TimecodeClock clock(30, f.sources());
        const TimecodeStatus s = clock.status(nullptr);
        EXPECT_EQ(s.rate, 30);
        EXPECT_EQ(s.source, "clock");
        EXPECT_EQ(formatTimecode(s.current), "10:30:00:00");
        EXPECT_TRUE(s.clock.synchronised);
        EXPECT_EQ(s.clock.est_error_us, 250.0);
        EXPECT_EQ(s.clock.max_error_us, 1500.0);
        EXPECT_TRUE(s.warning.empty()) << s.warning;
        EXPECT_FALSE(s.ltc_enabled);
    }
    f.sync = ClockSync{true, false, 16'000'000.0, 16'000'000.0};
    TimecodeClock clock(30, f.sources());
    const TimecodeStatus s = clock.status(nullptr);
    EXPECT_FALSE(s.clock.synchronised);
    EXPECT_NE(s.warning.find("not synchronised"), std::string::npos) << s.warning;
}

// The real clocks: a frame captured now gets the time of day `date` would print, and the
// status carries what adjtimex(2) says.
TEST(TimecodeClock, RealClockAgreesWithLocaltime) {
    TimecodeClock clock(30);
    const std::int64_t mono = monotonicNowNs();
    timespec real{};
    clock_gettime(CLOCK_REALTIME, &real);
    tm local{};
    localtime_r(&real.tv_sec, &local);
    const std::int64_t tod =
        ((local.tm_hour * 60LL + local.tm_min) * 60 + local.tm_sec) * kS + real.tv_nsec;
    const std::int64_t stamped = nsOfDay(clock.stamp(mono));
    std::int64_t diff = wrapDayDifferenceNs(stamped - tod);
    EXPECT_LT(std::abs(diff), 2'000'000) << "within 2 ms (the reads are microseconds apart)";
    EXPECT_LT(clock.bracketNs(), 1'000'000);

    timex tx{};
    const int state = ntp_adjtime(&tx);
    const ClockSync s = clock.sync();
    EXPECT_EQ(s.known, state >= 0);
    EXPECT_EQ(s.synchronised, (tx.status & STA_UNSYNC) == 0 && state != TIME_ERROR);
    EXPECT_GT(s.max_error_us, 0.0);
    std::printf("this machine: adjtimex state %d, %s, est. error %.0f us, max %.0f us\n", state,
                s.synchronised ? "synchronised" : "NOT synchronised", s.est_error_us,
                s.max_error_us);
}

TEST(TimecodeClock, RefreshThreadRefreshesAboutOnceASecond) {
    std::atomic<int> syncs{0};
    TimecodeClockSources s;
    s.sync = [&] {
        ++syncs;
        return readAdjtimex();
    };
    TimecodeClock clock(30, s);
    EXPECT_EQ(syncs.load(), 1);
    clock.start();
    std::this_thread::sleep_for(std::chrono::milliseconds(2300));
    clock.stop();
    clock.stop();  // twice is harmless
    EXPECT_GE(syncs.load(), 2);
    EXPECT_LE(syncs.load(), 4);
}

TEST(WrapDayDifference, IntoPlusMinusTwelveHours) {
    EXPECT_EQ(wrapDayDifferenceNs(kNsPerDay - kS), -kS);
    EXPECT_EQ(wrapDayDifferenceNs(-kNsPerDay + kS), kS);
    EXPECT_EQ(wrapDayDifferenceNs(5 * kS), 5 * kS);
}

}  // namespace
}  // namespace facebox
