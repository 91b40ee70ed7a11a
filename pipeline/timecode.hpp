// Timecode (issue 14): SMPTE-style hh:mm:ss:ff at a whole frame rate (24, 25, 30, 50 or 60,
// non-drop) plus the sub-frame, from a time of day in nanoseconds. Pure arithmetic: where the
// time of day comes from (the capture timestamp mapped to the real-time clock, or LTC) is the
// daemon's business (firmware-app/daemon/timecode_clock.hpp).
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

namespace facebox {

// The rates a timecode may run at (non-drop-frame; 29.97 material is not a facebox target).
bool isTimecodeRate(int rate);

struct Timecode {
    int hours = 0, minutes = 0, seconds = 0, frames = 0;
    float subframe = 0.0f;  // [0, 1): how far into the frame
    int rate = 30;

    // Frames since midnight (hours*3600 + ...) * rate + frames.
    [[nodiscard]] std::int64_t frameOfDay() const {
        return ((static_cast<std::int64_t>(hours) * 60 + minutes) * 60 + seconds) * rate + frames;
    }
    bool operator==(const Timecode& o) const {
        return hours == o.hours && minutes == o.minutes && seconds == o.seconds &&
               frames == o.frames && subframe == o.subframe && rate == o.rate;
    }
};

constexpr std::int64_t kNsPerDay = 86'400LL * 1'000'000'000LL;

// The timecode of `ns_of_day` nanoseconds after midnight (taken modulo a day, negative values
// wrap to the previous day's end). `rate` must satisfy isTimecodeRate.
Timecode timecodeOfDay(std::int64_t ns_of_day, int rate);
// Back: the nanoseconds after midnight at which that timecode (and sub-frame) begins.
std::int64_t nsOfDay(const Timecode& tc);

// Signed difference of two times of day, wrapped into [-12 h, 12 h) (LTC vs clock offsets,
// a timecode against an expected time across midnight).
std::int64_t wrapDayDifferenceNs(std::int64_t a_minus_b);

// "hh:mm:ss:ff".
std::string formatTimecode(const Timecode& tc);
// Live Link Face's CSV form, "hh:mm:ss:ff.mmm": the sub-frame in thousandths of a frame.
std::string formatTimecodeMillis(const Timecode& tc);
// The same into `out` (at least 16 bytes; allocation-free, for per-frame rows); its length.
int formatTimecodeMillis(const Timecode& tc, char* out, std::size_t size);
// Parses either form (frames < rate, the fields in range); nullopt otherwise.
std::optional<Timecode> parseTimecode(std::string_view text, int rate);

}  // namespace facebox
