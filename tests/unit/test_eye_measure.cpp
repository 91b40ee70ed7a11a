// The eye measurement (pipeline/eyes.hpp, pipeline/eye_runs.hpp) without hal/ (so the aarch64 cross
// build runs them too): the dark runs and their vectorised row-major form against the scalar walk,
// and a measurement on an eye drawn with the test frame's discs.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <vector>

#include "pipeline/eyes.hpp"
#include "test_frames.hpp"

namespace facebox {
namespace {

TEST(EyeMeasure, DarkRunFillsTheHighlightAndHasSubPixelEnds) {
    // 200 200 | 100 (half) | 40 40 250 40 40 | 200: threshold 120.
    const std::uint8_t p[] = {200, 200, 100, 40, 40, 250, 40, 40, 200, 200};
    const DarkRun r = longestDarkRun(p, 10, 1, 120.0F, 220.0F, 2);
    EXPECT_EQ(r.first, 2);
    EXPECT_EQ(r.last, 7);
    EXPECT_NEAR(r.lo, 1.0F + 80.0F / 100.0F, 1e-5);  // 200 -> 100 crosses 120 at 0.8
    EXPECT_NEAR(r.hi, 7.5F, 1e-5);
    const DarkRun cut = longestDarkRun(p, 10, 1, 120.0F, 255.0F, 2);  // no highlight fill
    EXPECT_EQ(cut.first, 2);
    EXPECT_EQ(cut.last, 4);
}

// The row-major (vectorised) column runs equal the scalar walk, column by column, on awkward
// sizes and on noise with runs, highlights and gaps of every length.
TEST(EyeMeasure, ColumnRunsEqualTheScalarReference) {
    std::uint32_t seed = 12345;
    const auto next = [&] {
        seed = seed * 1664525U + 1013904223U;
        return seed >> 8;
    };
    const int kMaxWidth = 70;
    ColumnRunState state(kMaxWidth);
    std::vector<DarkRun> out(kMaxWidth);
    int compared = 0;
    for (const int w : {1, 2, 3, 7, 16, 17, 33, 61, 70}) {
        // Both lane widths: 8-bit under 127 rows, 16-bit from 127.
        for (const int h : {1, 2, 5, 13, 31, 64, 126, 127, 128, 200}) {
            for (int trial = 0; trial < 7; ++trial) {
                std::vector<std::uint8_t> buf(static_cast<std::size_t>(w) * h);
                for (std::uint8_t& v : buf) {
                    const std::uint32_t k = next() % 10;
                    v = static_cast<std::uint8_t>(
                        k < 4 ? 20 + next() % 50 : (k < 8 ? 90 + next() % 80 : 200 + next() % 56));
                }
                // Then the ends of the scale: nothing dark / everything a highlight, everything
                // dark, nothing a highlight.
                const float t_dark = trial < 4 ? 70.0F + static_cast<float>(trial) * 10.5F
                                               : (trial == 4 ? 0.0F : (trial == 5 ? 300.0F : 1.5F));
                const float t_spec = trial < 4 ? 215.0F + static_cast<float>(trial)
                                               : (trial == 4 ? -5.0F : (trial == 5 ? 254.5F : 300.0F));
                const int gap = 1 + trial % 4;
                columnDarkRuns(buf.data(), w, h, t_dark, t_spec, gap, state, out.data());
                for (int c = 0; c < w; ++c) {
                    const DarkRun ref = longestDarkRun(buf.data() + c, h, w, t_dark, t_spec, gap);
                    ASSERT_EQ(out[c].first, ref.first) << w << "x" << h << " column " << c;
                    ASSERT_EQ(out[c].last, ref.last) << w << "x" << h << " column " << c;
                    ASSERT_EQ(out[c].lo, ref.lo);
                    ASSERT_EQ(out[c].hi, ref.hi);
                    ++compared;
                }
            }
        }
    }
    EXPECT_GT(compared, 4000);
}

// Sclera, iris, pupil and highlight discs on skin: the pupil is the iris's centre; the same
// frame without the eye (closed) is not found and holds it.
TEST(EyeMeasure, FindsADrawnEyeAndHoldsItWhenGone) {
    testing::TestFrame canvas(320, 160);
    EyeMeasurer m;
    const Rect window{100, 48, 220, 112};
    for (const Vec2 c : {Vec2{160.3F, 80.6F}, Vec2{152.8F, 77.1F}, Vec2{168.45F, 83.2F}}) {
        canvas.clear();
        canvas.draw({{160.0F, 80.0F}, 28.0, {235, 228, 222}});
        canvas.draw({c, 11.5, {95, 65, 45}});
        canvas.draw({c, 4.8, {22, 16, 16}});
        canvas.draw({c + Vec2{-2.5F, -3.0F}, 2.0, {250, 250, 245}});
        const EyeObservation o = m.measure(canvas.view(), window);
        EXPECT_TRUE(o.found);
        EXPECT_GT(o.confidence, 0.8F);
        EXPECT_NEAR(o.pupil.x, c.x, 0.1F);
        EXPECT_NEAR(o.pupil.y, c.y, 0.1F);
        // The limbus is where the luma crosses the dark threshold, nearer the iris's level than
        // the sclera's: the radius comes out a little small (the centre does not move).
        EXPECT_NEAR(o.iris_radius, 11.3F, 0.3F);
        // The lids: the sclera disc's top and bottom in the pupil's column.
        const float half = std::sqrt(28.0F * 28.0F - (o.pupil.x - 160.0F) * (o.pupil.x - 160.0F));
        EXPECT_NEAR(o.upper_lid, 80.0F - half, 0.3F);
        EXPECT_NEAR(o.lower_lid, 80.0F + half, 0.3F);
    }
    const Vec2 last = m.measure(canvas.view(), window).pupil;
    canvas.clear();
    const EyeObservation gone = m.measure(canvas.view(), window);
    EXPECT_FALSE(gone.found);
    EXPECT_EQ(gone.confidence, 0.0F);
    EXPECT_EQ(gone.pupil.x, last.x);
    EXPECT_EQ(gone.pupil.y, last.y);
    EXPECT_EQ(gone.aperture, 0.0F);
}

// WarmRows reads one byte of every cache line of the rows it holds (the eyes' rows, read before
// the eyes measure them), and no more.
TEST(EyeMeasure, WarmRowsReadEachLineOfTheirRowsOnce) {
    std::vector<std::uint8_t> buf(2560 * 20, 1);
    FrameView f;
    f.width = 1280;
    f.height = 20;
    f.plane[0] = buf.data();
    f.stride[0] = 2560;
    WarmRows rows;
    rows.add({10, 2, 50, 8}, 2);    // rows 2, 4, 6; bytes 20 .. 99 of each
    rows.add({100, 0, 101, 1}, 1);  // one pixel
    rows.add({5, 5, 5, 9}, 1);      // empty: ignored
    ASSERT_EQ(rows.size(), 2U);
    std::uint32_t lines = 0;
    const auto linesOf = [&](int y, int b0, int b1) {
        const auto a = reinterpret_cast<std::uintptr_t>(buf.data() + y * 2560);
        return static_cast<std::uint32_t>((a + b1 - 1) / 64 - (a + b0) / 64 + 1);
    };
    for (int y = 2; y < 8; y += 2) lines += linesOf(y, 20, 100);
    lines += linesOf(0, 200, 202);
    EXPECT_EQ(rows.warm(f), lines);
    rows.clear();
    EXPECT_EQ(rows.size(), 0U);
    EXPECT_EQ(rows.warm(f), 0U);
}

// The rows the next measurement will read: the coarse pass's (the frame's multiples of its
// subsampling, inside the window), the box around the pupil and the lids' columns through it.
TEST(EyeMeasure, NamesTheRowsItWillRead) {
    testing::TestFrame canvas(320, 160);
    EyeMeasurer m;
    WarmRows rows;
    m.rowsToRead(rows);
    EXPECT_EQ(rows.size(), 0U) << "nothing before the first measurement";
    const Rect window{100, 47, 220, 112};
    canvas.draw({{160.0F, 80.0F}, 28.0, {235, 228, 222}});
    canvas.draw({{160.3F, 80.6F}, 11.5, {95, 65, 45}});
    canvas.draw({{160.3F, 80.6F}, 4.8, {22, 16, 16}});
    EyeObservation o;
    for (int i = 0; i < 3; ++i) o = m.measure(canvas.view(), window);
    ASSERT_TRUE(o.found);
    m.rowsToRead(rows);
    // Every row of the window: the coarse pass's every third row changes phase when the window
    // moves by a pixel, and the fine box round the pupil and the lids' columns lie inside it.
    ASSERT_EQ(rows.size(), 1U);
    EXPECT_EQ(rows.step(0), 1);
    EXPECT_EQ(rows.rect(0), window);
    // A window cut by the frame's edge is named as it was read, inside the frame.
    m.measure(canvas.view(), Rect{250, 100, 400, 200});
    rows.clear();
    m.rowsToRead(rows);
    ASSERT_EQ(rows.size(), 1U);
    EXPECT_EQ(rows.rect(0), (Rect{250, 100, 320, 160}));
    m.reset();
    rows.clear();
    m.rowsToRead(rows);
    EXPECT_EQ(rows.size(), 0U) << "reset forgets the window";
}

// The frame's format does not matter (only the Y plane is read), and a window cut by the frame's
// edge, too small, or larger than the buffers is measured (or refused) without reading outside.
TEST(EyeMeasure, AnyLumaLayoutAndAnyWindow) {
    testing::TestFrame canvas(320, 160);
    const Vec2 c{160.3F, 80.6F};
    canvas.draw({{160.0F, 80.0F}, 28.0, {235, 228, 222}});
    canvas.draw({c, 11.5, {95, 65, 45}});
    canvas.draw({c, 4.8, {22, 16, 16}});
    const FrameView yuyv = canvas.view();
    std::vector<std::uint8_t> y_plane(320 * 160);
    for (int i = 0; i < 320 * 160; ++i) y_plane[i] = yuyv.plane[0][2 * i];
    const std::vector<std::uint8_t> chroma(320 * 160, 128);
    FrameView planar;
    planar.format = PixelFormat::Yuv420p;
    planar.width = 320;
    planar.height = 160;
    planar.plane[0] = y_plane.data();
    planar.plane[1] = planar.plane[2] = chroma.data();
    planar.stride[0] = 320;
    planar.stride[1] = planar.stride[2] = 160;
    const Rect window{100, 48, 220, 112};
    EyeMeasurer a;
    EyeMeasurer b;
    const EyeObservation oa = a.measure(yuyv, window);
    const EyeObservation ob = b.measure(planar, window);
    EXPECT_TRUE(oa.found);
    EXPECT_EQ(oa.pupil.x, ob.pupil.x);
    EXPECT_EQ(oa.pupil.y, ob.pupil.y);
    EXPECT_EQ(oa.aperture, ob.aperture);

    EyeMeasurer m;
    // Cut by the frame's edges (the eye is still inside): clipped, still found.
    EXPECT_TRUE(m.measure(yuyv, Rect{100, -40, 400, 112}).found);
    // Far outside, empty or tiny: nothing found, nothing read.
    EXPECT_FALSE(m.measure(yuyv, Rect{-500, -500, -300, -400}).found);
    EXPECT_FALSE(m.measure(yuyv, Rect{150, 70, 150, 70}).found);
    EXPECT_FALSE(m.measure(yuyv, Rect{150, 70, 155, 75}).found);
    // Larger than the buffers: its centre part.
    EyeMeasurerOptions small;
    small.max_width = 130;
    small.max_height = 70;
    EyeMeasurer s(small);
    const EyeObservation os = s.measure(yuyv, Rect{0, 0, 320, 160});
    EXPECT_TRUE(os.found);
    EXPECT_NEAR(os.pupil.x, c.x, 0.1F);
    EXPECT_NEAR(os.pupil.y, c.y, 0.1F);
}

}  // namespace
}  // namespace facebox
