// The one clock of the box: CLOCK_MONOTONIC in nanoseconds. It is the clock of V4L2 and
// libcamera buffer timestamps and of kernel GPIO event timestamps (Linux >= 5.7), so capture
// times, button edges, timeouts and latencies all compare directly.
#pragma once

#include <time.h>

#include <cstdint>

namespace facebox {

inline std::int64_t monotonicNowNs() {
    timespec ts{};
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000LL + ts.tv_nsec;
}

}  // namespace facebox
