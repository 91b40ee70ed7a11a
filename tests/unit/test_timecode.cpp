#include "pipeline/timecode.hpp"

#include <gtest/gtest.h>

namespace facebox {
namespace {

constexpr std::int64_t kSec = 1'000'000'000LL;

TEST(Timecode, OfDayAtEveryRate) {
    for (int rate : {24, 25, 30, 50, 60}) {
        SCOPED_TRACE(rate);
        // 10:23:45 and 7 frames, a quarter into the frame.
        const std::int64_t ns = (10 * 3600 + 23 * 60 + 45) * kSec + (7 * kSec) / rate +
                                kSec / (4 * rate);
        const Timecode tc = timecodeOfDay(ns, rate);
        EXPECT_EQ(tc.hours, 10);
        EXPECT_EQ(tc.minutes, 23);
        EXPECT_EQ(tc.seconds, 45);
        EXPECT_EQ(tc.frames, 7);
        EXPECT_NEAR(tc.subframe, 0.25f, 1e-3f);
        EXPECT_EQ(tc.rate, rate);
        EXPECT_NEAR(static_cast<double>(nsOfDay(tc)), static_cast<double>(ns), 2.0);
    }
}

TEST(Timecode, EdgesOfTheDayAndOfAFrame) {
    Timecode last = timecodeOfDay(kNsPerDay - 1, 25);
    EXPECT_EQ(formatTimecode(last), "23:59:59:24");
    EXPECT_LT(last.subframe, 1.0f);
    EXPECT_EQ(formatTimecode(timecodeOfDay(kNsPerDay, 25)), "00:00:00:00");  // wraps
    EXPECT_EQ(formatTimecode(timecodeOfDay(-kSec / 25, 25)), "23:59:59:24");
    // Exactly on a frame boundary: that frame, sub-frame 0.
    const Timecode on = timecodeOfDay(3 * kSec + 2 * kSec / 50, 50);
    EXPECT_EQ(formatTimecode(on), "00:00:03:02");
    EXPECT_EQ(on.subframe, 0.0f);
    EXPECT_EQ(on.frameOfDay(), 3 * 50 + 2);
}

TEST(Timecode, FormatsAndParsesBothForms) {
    Timecode tc;
    tc.hours = 1;
    tc.minutes = 2;
    tc.seconds = 3;
    tc.frames = 4;
    tc.subframe = 0.5f;
    tc.rate = 30;
    EXPECT_EQ(formatTimecode(tc), "01:02:03:04");
    EXPECT_EQ(formatTimecodeMillis(tc), "01:02:03:04.500");
    auto back = parseTimecode("01:02:03:04.500", 30);
    ASSERT_TRUE(back);
    EXPECT_EQ(*back, tc);
    auto plain = parseTimecode("23:59:59:29", 30);
    ASSERT_TRUE(plain);
    EXPECT_EQ(plain->frames, 29);
    EXPECT_EQ(plain->subframe, 0.0f);
    EXPECT_EQ(parseTimecode("01:02:03:04.5", 30)->subframe, 0.5f);
    for (const char* bad : {"", "1:02:03:04", "01:02:03:30", "24:00:00:00", "01:60:00:00",
                            "01-02-03-04", "01:02:03:04.", "01:02:03:04.1234", "01:02:03:0a"}) {
        EXPECT_FALSE(parseTimecode(bad, 30)) << bad;
    }
    EXPECT_FALSE(parseTimecode("01:02:03:04", 29));
}

TEST(Timecode, OnlyWholeStandardRates) {
    for (int rate : {24, 25, 30, 50, 60}) EXPECT_TRUE(isTimecodeRate(rate));
    for (int rate : {0, -1, 29, 48, 120}) EXPECT_FALSE(isTimecodeRate(rate));
}

}  // namespace
}  // namespace facebox
