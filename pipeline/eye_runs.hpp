// Dark runs: the longest run of dark pixels along a column (or row) of a luma buffer, with
// sub-pixel ends, the eye measurement's one hot kernel (pipeline/eyes.hpp). A bright pixel (a
// specular highlight) inside a run, up to `gap` of them, does not end it.
//
// Two forms with the same results: longestDarkRun walks one column (the scalar reference),
// columnDarkRuns does every column of a buffer a row at a time, branch-free, so the compiler
// vectorises it (SSE2 / NEON: 8-bit lanes under 127 rows, the eye windows' buffers; 16-bit
// lanes above); tests/unit/test_eye_measure.cpp compares them on awkward sizes. Allocation-free given a ColumnRunState.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

namespace facebox {

// A run of dark pixels: first/last index (inclusive; -1: none) and its sub-pixel ends, where
// the luma crosses the threshold between the run's end pixels and their neighbours.
struct DarkRun {
    int first = -1;
    int last = -1;
    float lo = 0.0F;
    float hi = 0.0F;
    [[nodiscard]] bool valid() const { return first >= 0; }
    [[nodiscard]] float length() const { return hi - lo; }
};

// Scratch of columnDarkRuns: per column, the open run and the longest so far.
struct ColumnRunState {
    explicit ColumnRunState(int max_width);  // heights up to 32767 (16-bit indices)
    // start, last, best first, best last, best length: 8-bit under 127 rows, 16-bit above.
    std::array<std::vector<std::int8_t>, 5> narrow;
    std::array<std::vector<std::int16_t>, 5> wide;
};

// The longest run (in pixels; the first of equals) of pixels darker than t_dark along `n`
// pixels (stride `step`) of `p`; pixels brighter than t_spec inside a run, up to `gap` of them,
// do not end it. Not valid() when there is none.
DarkRun longestDarkRun(const std::uint8_t* p, int n, int step, float t_dark, float t_spec, int gap);

// longestDarkRun for every column of a w x h row-major buffer (w <= the state's max_width):
// out[c] equals longestDarkRun(buf + c, h, w, t_dark, t_spec, gap).
void columnDarkRuns(const std::uint8_t* buf, int w, int h, float t_dark, float t_spec, int gap,
                    ColumnRunState& state, DarkRun* out);

}  // namespace facebox
