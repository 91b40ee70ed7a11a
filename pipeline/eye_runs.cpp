// Dark runs (see eye_runs.hpp).
#include "pipeline/eye_runs.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>

namespace facebox {
namespace {

// Where the luma crosses t between a pixel at index i (value a) and i + 1 (value b).
float crossing(int i, float a, float b, float t) {
    const float d = a - b;
    if (d == 0.0F) return static_cast<float>(i) + 0.5F;
    return static_cast<float>(i) + std::clamp((a - t) / d, 0.0F, 1.0F);
}

// The sub-pixel ends of the dark run [s, e] along p (n pixels, stride step).
DarkRun runEnds(const std::uint8_t* p, int n, int step, int s, int e, float t_dark) {
    const float lo = s > 0 ? crossing(s - 1, p[(s - 1) * step], p[s * step], t_dark)
                           : static_cast<float>(s) - 0.5F;
    const float hi = e + 1 < n ? crossing(e, p[e * step], p[(e + 1) * step], t_dark)
                               : static_cast<float>(e) + 0.5F;
    return {s, e, lo, hi};
}

// Integer thresholds: v < t_dark and v > t_spec for the integers v.
int darkBelow(float t_dark) {
    return static_cast<int>(std::ceil(t_dark));
}
int specAbove(float t_spec) {
    return static_cast<int>(std::floor(t_spec));
}

}  // namespace

DarkRun longestDarkRun(const std::uint8_t* p, int n, int step, float t_dark, float t_spec,
                       int gap) {
    int best_first = -1;
    int best_last = -1;
    int best_len = 0;
    int start = -1;
    int last = -1;
    const auto close = [&] {
        if (last - start + 1 > best_len) {
            best_len = last - start + 1;
            best_first = start;
            best_last = last;
        }
        start = -1;
    };
    const int dark_below = darkBelow(t_dark);
    const int spec_above = specAbove(t_spec);
    for (int i = 0; i < n; ++i) {
        const int v = p[i * step];
        if (v < dark_below) {
            if (start < 0) start = i;
            last = i;
        } else if (start >= 0 && v > spec_above && i - last <= gap) {
            continue;  // a highlight inside the pupil or iris: the run goes on after it
        } else if (start >= 0) {
            close();
        }
    }
    if (start >= 0) close();
    return best_first < 0 ? DarkRun{} : runEnds(p, n, step, best_first, best_last, t_dark);
}

ColumnRunState::ColumnRunState(int max_width) {
    const auto n = static_cast<std::size_t>(std::max(max_width, 1));
    start.resize(n);
    last.resize(n);
    best_first.resize(n);
    best_last.resize(n);
    best_len.resize(n);
    start8.resize(n);
    last8.resize(n);
    best_first8.resize(n);
    best_last8.resize(n);
    best_len8.resize(n);
}

namespace {

// The same state machine in 8-bit lanes, for buffers under 127 rows (the eye windows' coarse
// and fine buffers: 16 columns per SSE2 / NEON vector instead of 8). Row indices, run
// lengths and the gap fit a signed byte; -1 is "none". The thresholds are turned into byte
// comparisons that keep v < dark_below and v > spec_above exact for every byte value.
void columnDarkRuns8(const std::uint8_t* buf, int w, int h, int dark_below, int spec_above,
                     int gap, ColumnRunState& st, DarkRun* out, float t_dark) {
    std::int8_t* __restrict start = st.start8.data();
    std::int8_t* __restrict last = st.last8.data();
    std::int8_t* __restrict bfirst = st.best_first8.data();
    std::int8_t* __restrict blast = st.best_last8.data();
    std::int8_t* __restrict blen = st.best_len8.data();
    for (int c = 0; c < w; ++c) {
        start[c] = -1;
        last[c] = -1;
        bfirst[c] = -1;
        blast[c] = -1;
        blen[c] = 0;
    }
    // v < dark_below: all bytes when dark_below > 255, none when <= 0; v > spec_above: all when
    // spec_above < 0, none when >= 255. As masks: v < d  <=>  min(v, d - 1) == v (d in 1..255).
    const bool all_dark = dark_below > 255;
    const bool no_dark = dark_below <= 0;
    const auto d1 = static_cast<std::uint8_t>(std::clamp(dark_below - 1, 0, 255));
    const bool all_spec = spec_above < 0;
    const bool no_spec = spec_above >= 255;
    const auto s1 = static_cast<std::uint8_t>(std::clamp(spec_above + 1, 0, 255));
    const auto g = static_cast<std::int8_t>(std::clamp(gap, -128, 127));
    const auto pick = [](std::int8_t m, std::int8_t a, std::int8_t b) {
        return static_cast<std::int8_t>(b ^ ((a ^ b) & m));
    };
    for (int ri = 0; ri < h; ++ri) {
        const auto r = static_cast<std::int8_t>(ri);
        const std::uint8_t* __restrict row = buf + static_cast<std::ptrdiff_t>(ri) * w;
#pragma GCC ivdep  // the five state arrays and the row never overlap
        for (int c = 0; c < w; ++c) {
            const std::uint8_t v = row[c];
            const std::int8_t s = start[c];
            const std::int8_t l = last[c];
            const auto in = static_cast<std::int8_t>(-static_cast<std::int8_t>(s >= 0));
            const bool is_dark = all_dark || (!no_dark && v <= d1);
            const bool is_spec = all_spec || (!no_spec && v >= s1);
            const auto dark = static_cast<std::int8_t>(-static_cast<std::int8_t>(is_dark));
            const auto bridge = static_cast<std::int8_t>(
                in & -static_cast<std::int8_t>(is_spec) &
                -static_cast<std::int8_t>(static_cast<std::int8_t>(r - l) <= g));
            const auto close = static_cast<std::int8_t>(in & ~dark & ~bridge);
            const auto len = static_cast<std::int8_t>(l - s + 1);
            const auto better =
                static_cast<std::int8_t>(close & -static_cast<std::int8_t>(len > blen[c]));
            bfirst[c] = pick(better, s, bfirst[c]);
            blast[c] = pick(better, l, blast[c]);
            blen[c] = pick(better, len, blen[c]);
            start[c] = pick(dark, pick(in, s, r), pick(close, -1, s));
            last[c] = pick(dark, r, l);
        }
    }
    for (int c = 0; c < w; ++c) {
        if (start[c] >= 0 && last[c] - start[c] + 1 > blen[c]) {
            bfirst[c] = start[c];
            blast[c] = last[c];
        }
        out[c] = bfirst[c] < 0 ? DarkRun{} : runEnds(buf + c, h, w, bfirst[c], blast[c], t_dark);
    }
}

}  // namespace

// longestDarkRun's state machine for every column at once, a row at a time, written without
// branches so that the compiler vectorises the inner loop (the column-wise scalar walk is
// strided and mispredicts at every run end; it was 40 % of the measurement's time).
void columnDarkRuns(const std::uint8_t* buf, int w, int h, float t_dark, float t_spec, int gap,
                    ColumnRunState& st, DarkRun* out) {
    if (h < 127) {
        columnDarkRuns8(buf, w, h, darkBelow(t_dark), specAbove(t_spec), gap, st, out, t_dark);
        return;
    }
    std::int16_t* __restrict start = st.start.data();
    std::int16_t* __restrict last = st.last.data();
    std::int16_t* __restrict bfirst = st.best_first.data();
    std::int16_t* __restrict blast = st.best_last.data();
    std::int16_t* __restrict blen = st.best_len.data();
    for (int c = 0; c < w; ++c) {
        start[c] = -1;
        last[c] = -1;
        bfirst[c] = -1;
        blast[c] = -1;
        blen[c] = 0;
    }
    const auto dark_below = static_cast<std::int16_t>(std::clamp(darkBelow(t_dark), -1, 256));
    const auto spec_above = static_cast<std::int16_t>(std::clamp(specAbove(t_spec), -1, 256));
    // Masks are 0 or -1 (all bits): pick(m, a, b) = m ? a : b without a branch.
    const auto pick = [](std::int16_t m, std::int16_t a, std::int16_t b) {
        return static_cast<std::int16_t>(b ^ ((a ^ b) & m));
    };
    for (int ri = 0; ri < h; ++ri) {
        const auto r = static_cast<std::int16_t>(ri);
        const std::uint8_t* __restrict row = buf + static_cast<std::ptrdiff_t>(ri) * w;
#pragma GCC ivdep  // the five state arrays and the row never overlap
        for (int c = 0; c < w; ++c) {
            const std::int16_t v = row[c];  // 16-bit lanes: twice as many per vector as 32
            const std::int16_t s = start[c];
            const std::int16_t l = last[c];
            const std::int16_t in = -static_cast<std::int16_t>(s >= 0);
            const std::int16_t dark = -static_cast<std::int16_t>(v < dark_below);
            const auto bridge =
                static_cast<std::int16_t>(in & -static_cast<std::int16_t>(v > spec_above) &
                                          -static_cast<std::int16_t>(r - l <= gap));
            const auto close = static_cast<std::int16_t>(in & ~dark & ~bridge);
            const auto len = static_cast<std::int16_t>(l - s + 1);
            const auto better =
                static_cast<std::int16_t>(close & -static_cast<std::int16_t>(len > blen[c]));
            bfirst[c] = pick(better, s, bfirst[c]);
            blast[c] = pick(better, l, blast[c]);
            blen[c] = pick(better, len, blen[c]);
            start[c] = pick(dark, pick(in, s, r), pick(close, -1, s));
            last[c] = pick(dark, r, l);
        }
    }
    for (int c = 0; c < w; ++c) {
        if (start[c] >= 0 && last[c] - start[c] + 1 > blen[c]) {
            bfirst[c] = start[c];
            blast[c] = last[c];
        }
        out[c] = bfirst[c] < 0 ? DarkRun{} : runEnds(buf + c, h, w, bfirst[c], blast[c], t_dark);
    }
}

}  // namespace facebox
