// Dark runs (see eye_runs.hpp).
#include "pipeline/eye_runs.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>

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
    for (auto& v : narrow) v.resize(n);
    for (auto& v : wide) v.resize(n);
}

namespace {

// longestDarkRun's state machine for every column at once, a row at a time, written without
// branches so that the compiler vectorises the inner loop (the column-wise scalar walk is
// strided and mispredicts at every run end; it was 40 % of the measurement's time). Lane is
// the state's width: int8_t for buffers under 127 rows (row indices, run lengths and the gap
// fit a signed byte; 16 columns per SSE2 / NEON vector), int16_t above. -1 is "none". The
// thresholds become byte comparisons that keep v < dark_below and v > spec_above exact for
// every byte value.
template <class Lane>
void columnDarkRunsOf(const std::uint8_t* buf, int w, int h, float t_dark, float t_spec, int gap,
                      std::vector<Lane>* state, DarkRun* out) {
    Lane* __restrict start = state[0].data();
    Lane* __restrict last = state[1].data();
    Lane* __restrict bfirst = state[2].data();
    Lane* __restrict blast = state[3].data();
    Lane* __restrict blen = state[4].data();
    for (int c = 0; c < w; ++c) {
        start[c] = -1;
        last[c] = -1;
        bfirst[c] = -1;
        blast[c] = -1;
        blen[c] = 0;
    }
    // v < dark_below: every byte when dark_below > 255, none when <= 0, else v <= dark_below - 1;
    // v > spec_above: every byte when spec_above < 0, none when >= 255, else v >= spec_above + 1.
    const int dark_below = darkBelow(t_dark);
    const int spec_above = specAbove(t_spec);
    const bool all_dark = dark_below > 255;
    const bool no_dark = dark_below <= 0;
    const auto d1 = static_cast<std::uint8_t>(std::clamp(dark_below - 1, 0, 255));
    const bool all_spec = spec_above < 0;
    const bool no_spec = spec_above >= 255;
    const auto s1 = static_cast<std::uint8_t>(std::clamp(spec_above + 1, 0, 255));
    const auto g = static_cast<Lane>(std::clamp<int>(gap, std::numeric_limits<Lane>::min(),
                                                     std::numeric_limits<Lane>::max()));
    // Masks are 0 or -1 (all bits): pick(m, a, b) = m ? a : b without a branch.
    const auto pick = [](Lane m, Lane a, Lane b) { return static_cast<Lane>(b ^ ((a ^ b) & m)); };
    const auto mask = [](bool v) { return static_cast<Lane>(-static_cast<Lane>(v)); };
    for (int ri = 0; ri < h; ++ri) {
        const auto r = static_cast<Lane>(ri);
        const std::uint8_t* __restrict row = buf + static_cast<std::ptrdiff_t>(ri) * w;
#pragma GCC ivdep  // the five state arrays and the row never overlap
        for (int c = 0; c < w; ++c) {
            const std::uint8_t v = row[c];
            const Lane s = start[c];
            const Lane l = last[c];
            const Lane in = mask(s >= 0);
            const Lane dark = mask(all_dark || (!no_dark && v <= d1));
            const bool spec = all_spec || (!no_spec && v >= s1);
            const auto bridge =
                static_cast<Lane>(in & mask(spec) & mask(static_cast<Lane>(r - l) <= g));
            const auto close = static_cast<Lane>(in & ~dark & ~bridge);
            const auto len = static_cast<Lane>(l - s + 1);
            const auto better = static_cast<Lane>(close & mask(len > blen[c]));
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

void columnDarkRuns(const std::uint8_t* buf, int w, int h, float t_dark, float t_spec, int gap,
                    ColumnRunState& st, DarkRun* out) {
    if (h < 127) {
        columnDarkRunsOf(buf, w, h, t_dark, t_spec, gap, st.narrow.data(), out);
    } else {
        columnDarkRunsOf(buf, w, h, t_dark, t_spec, gap, st.wide.data(), out);
    }
}

}  // namespace facebox
