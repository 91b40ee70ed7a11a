#include "pipeline/timecode.hpp"

#include <cmath>
#include <cstdio>

namespace facebox {

bool isTimecodeRate(int rate) {
    return rate == 24 || rate == 25 || rate == 30 || rate == 50 || rate == 60;
}

Timecode timecodeOfDay(std::int64_t ns_of_day, int rate) {
    std::int64_t ns = ns_of_day % kNsPerDay;
    if (ns < 0) ns += kNsPerDay;
    // Whole frames and the remainder, in integers: ns * rate fits easily (8.64e13 * 60).
    const std::int64_t scaled = ns * rate;
    const std::int64_t frame_of_day = scaled / 1'000'000'000LL;
    const std::int64_t rest = scaled % 1'000'000'000LL;
    Timecode tc;
    tc.rate = rate;
    tc.frames = static_cast<int>(frame_of_day % rate);
    const std::int64_t second_of_day = frame_of_day / rate;
    tc.seconds = static_cast<int>(second_of_day % 60);
    tc.minutes = static_cast<int>(second_of_day / 60 % 60);
    tc.hours = static_cast<int>(second_of_day / 3600);
    tc.subframe = static_cast<float>(static_cast<double>(rest) / 1e9);
    if (tc.subframe >= 1.0f) tc.subframe = std::nextafter(1.0f, 0.0f);
    return tc;
}

std::int64_t nsOfDay(const Timecode& tc) {
    const double frames = static_cast<double>(tc.frameOfDay()) + tc.subframe;
    return static_cast<std::int64_t>(std::llround(frames * 1e9 / tc.rate));
}

std::int64_t wrapDayDifferenceNs(std::int64_t d) {
    constexpr std::int64_t half = kNsPerDay / 2;
    d %= kNsPerDay;
    if (d >= half) d -= kNsPerDay;
    if (d < -half) d += kNsPerDay;
    return d;
}

std::string formatTimecode(const Timecode& tc) {
    char text[32];
    std::snprintf(text, sizeof text, "%02d:%02d:%02d:%02d", tc.hours, tc.minutes, tc.seconds,
                  tc.frames);
    return text;
}

int formatTimecodeMillis(const Timecode& tc, char* out, std::size_t size) {
    int millis = static_cast<int>(tc.subframe * 1000.0f);
    if (millis > 999) millis = 999;
    if (millis < 0) millis = 0;
    return std::snprintf(out, size, "%02d:%02d:%02d:%02d.%03d", tc.hours, tc.minutes, tc.seconds,
                         tc.frames, millis);
}

std::string formatTimecodeMillis(const Timecode& tc) {
    char text[40];
    formatTimecodeMillis(tc, text, sizeof text);
    return text;
}

std::optional<Timecode> parseTimecode(std::string_view text, int rate) {
    if (!isTimecodeRate(rate)) return std::nullopt;
    // hh:mm:ss:ff with exactly two digits a field, then optionally .mmm (1-3 digits).
    if (text.size() < 11) return std::nullopt;
    const auto two = [&](std::size_t at, int& out) {
        if (text[at] < '0' || text[at] > '9' || text[at + 1] < '0' || text[at + 1] > '9') {
            return false;
        }
        out = (text[at] - '0') * 10 + (text[at + 1] - '0');
        return true;
    };
    Timecode tc;
    tc.rate = rate;
    if (!two(0, tc.hours) || text[2] != ':' || !two(3, tc.minutes) || text[5] != ':' ||
        !two(6, tc.seconds) || text[8] != ':' || !two(9, tc.frames)) {
        return std::nullopt;
    }
    if (tc.hours > 23 || tc.minutes > 59 || tc.seconds > 59 || tc.frames >= rate) {
        return std::nullopt;
    }
    if (text.size() == 11) return tc;
    if (text[11] != '.' || text.size() < 13 || text.size() > 15) return std::nullopt;
    int millis = 0, digits = 0;
    for (std::size_t i = 12; i < text.size(); ++i, ++digits) {
        if (text[i] < '0' || text[i] > '9') return std::nullopt;
        millis = millis * 10 + (text[i] - '0');
    }
    for (; digits < 3; ++digits) millis *= 10;
    tc.subframe = static_cast<float>(millis) / 1000.0f;
    return tc;
}

}  // namespace facebox
