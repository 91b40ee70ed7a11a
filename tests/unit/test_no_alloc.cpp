// The per-frame hot path allocates nothing: this binary interposes the C allocator (through
// tests/support/alloc_counter.hpp; glibc
// documents replacing malloc/free/calloc/realloc in the executable; we forward to the
// __libc_* originals) and the C++ operator new, counts calls while armed, and runs 1000 frames
// of the real pipeline (tracking with markers lost and re-acquired, smoothing, solving with
// the lost set changing) after warm-up. Eigen allocates through malloc, so it is covered.
// Own binary on purpose: the interposition must not leak into other tests. Skipped under
// AddressSanitizer, which owns the allocator there.
#include <array>
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>

#include "pipeline/calibration.hpp"
#include "pipeline/eyes.hpp"
#include "pipeline/pipeline.hpp"
#include "test_frames.hpp"
#ifdef FACEBOX_WITH_HAL_LENS
#include "hal/lens.hpp"
#endif
#ifdef FACEBOX_WITH_TIMECODE
#include "firmware-app/daemon/timecode_clock.hpp"
#include "hal/clock.hpp"
#endif

#include "tests/support/alloc_counter.hpp"
#ifdef FACEBOX_ALLOC_ASAN
#define FACEBOX_ASAN 1
#endif

namespace {
// Every thread's allocations count here (the interposer is tests/support/alloc_counter.hpp).
std::atomic<bool>& g_armed = facebox::testing::g_any_thread_armed;
std::atomic<long>& g_allocations = facebox::testing::g_any_thread_allocations;
}  // namespace

namespace facebox {
namespace {

// A two-region face: 12 markers, 6 blendshapes, two eyes, on a 960x640 frame.
Layout testLayout() {
    Layout l;
    l.regions = {"upper", "lower"};
    for (int i = 0; i < 12; ++i) {
        const int region = i < 4 ? 0 : 1;
        const float x = 400.0F + 80.0F * static_cast<float>(i % 6);
        const float y = region == 0 ? 200.0F : 400.0F + 80.0F * static_cast<float>((i - 4) / 4);
        l.markers.push_back(MarkerDef{std::string("m").append(std::to_string(i)),
                                      i % 2 ? MarkerColor::Green : MarkerColor::Blue,
                                      {x, y}, 28, 28, region});
    }
    for (int g = 0; g < 3; ++g) l.groups.push_back(GroupDef{std::string("g").append(std::to_string(g)), g == 0 ? 0 : 1});
    for (int b = 0; b < 6; ++b) {
        BlendshapeDef d{std::string("b").append(std::to_string(b)), b / 2, std::vector<float>(12, 0.0F)};
        const int region = l.groups[d.group].region;
        for (int m : l.regionMarkers(region)) d.influence[m] = (m % 2 == b % 2) ? 1.0F : 0.0F;
        l.blendshapes.push_back(d);
    }
    // One eye between the upper dots and the lower ones, one above m6 alone (which is covered
    // now and then: the eye not measured).
    l.eyes.push_back(EyeDef{EyeSide::Left, {1, 2}, {0.0F, 90.0F}, 120, 64});
    l.eyes.push_back(EyeDef{EyeSide::Right, {6}, {0.0F, -70.0F}, 96, 56});
    return l;
}

// The eyes testLayout() places at rest, looking `gaze` px to the side.
void drawEyes(testing::TestFrame& canvas, float gaze) {
    for (const Vec2 centre : {Vec2{520.0F, 290.0F}, Vec2{400.0F, 330.0F}}) {
        const Vec2 c = centre + Vec2{gaze, 0.0F};
        canvas.draw({centre, 24.0, {235, 228, 222}});
        canvas.draw({c, 11.5, {95, 65, 45}});
        canvas.draw({c, 4.8, {22, 16, 16}});
        canvas.draw({c + Vec2{-2.5F, -3.0F}, 2.0, {250, 250, 245}});
    }
}

Vec2 displacement(int group, int marker) {
    return Vec2{static_cast<float>((group * 7 + marker * 3) % 9) - 4.0F,
                static_cast<float>((group * 5 + marker * 11) % 13) - 6.0F};
}

// 1000 frames after warm-up with each smoothing filter; `lens` (may be null) undistorts.
void expectNoAllocation(Lens* lens) {
    const Layout layout = testLayout();
    std::vector<Vec2> rest;
    for (const MarkerDef& m : layout.markers) rest.push_back(m.at);
    std::vector<std::vector<Vec2>> poses;
    for (int g = 0; g < 3; ++g) {
        std::vector<Vec2> p = rest;
        for (int m : layout.regionMarkers(layout.groups[g].region)) p[m] = p[m] + displacement(g, m);
        poses.push_back(p);
    }
    auto profile = std::make_shared<Profile>(makeProfile(layout, rest, poses));
    // Calibrated eyes as well, so the eye channels are solved every frame.
    for (const EyeDef& e : layout.eyes) {
        EyeProfile eye;
        eye.side = e.side;
        Vec2 c{};
        for (const int a : e.anchors) c = c + rest[static_cast<std::size_t>(a)];
        c = (1.0F / static_cast<float>(e.anchors.size())) * c + e.offset;
        eye.rest = {c, c.y - 12.0F, c.y + 10.0F, 8.0F, 1.0F, 10};
        const std::array<Vec2, 4> look = {Vec2{9, 0}, Vec2{-9, 0}, Vec2{0, -6}, Vec2{0, 7}};
        for (int k = 0; k < 4; ++k) {
            eye.steps[static_cast<std::size_t>(k)] = eye.rest;
            eye.steps[static_cast<std::size_t>(k)].pupil = c + look[static_cast<std::size_t>(k)];
        }
        eye.steps[4] = {c, c.y + 2.0F, c.y + 3.0F, 0.0F, 0.0F, 10};  // closed
        eye.steps[5] = {c, c.y - 16.0F, c.y + 10.0F, 8.0F, 1.0F, 10};  // wide
        eye.steps[6] = {c, c.y - 11.0F, c.y + 6.0F, 8.0F, 1.0F, 10};   // squint
        profile->eyes.push_back(eye);
    }

    for (SmoothingFilter filter :
         {SmoothingFilter::MovingAverage, SmoothingFilter::OneEuro, SmoothingFilter::None}) {
        PipelineParams params;
        params.smoothing.filter = filter;
        params.eyes.smoothing = filter != SmoothingFilter::None;
        // The window-luma key too (its luma samples live on the stack).
        if (filter == SmoothingFilter::OneEuro) params.tracking.key = KeyMode::WindowLuma;
        Pipeline pipeline(layout, params, lens);
        pipeline.setProfile(profile, true);
        FrameResult result = pipeline.makeResult();

        // Pre-rendered frames: weights moving, one marker covered now and then.
        constexpr int kFrames = 20;
        testing::TestFrame canvas(960, 640);
        std::vector<std::vector<std::uint8_t>> yuyv;
        std::vector<FrameView> views;
        for (int f = 0; f < kFrames; ++f) {
            const float w = 0.5F + 0.5F * std::sin(static_cast<float>(f) * 0.6F);
            canvas.clear();
            for (std::size_t m = 0; m < layout.markers.size(); ++m) {
                if (f % 10 == 5 && m == 6) continue;  // covered: lost, then re-acquired
                Vec2 p = rest[m];
                for (int g = 0; g < 3; ++g) {
                    if (layout.markers[m].region == layout.groups[g].region) {
                        p = p + (g == 1 ? w : 1.0F - w) * displacement(g, static_cast<int>(m));
                    }
                }
                canvas.draw({p, 5.0, m % 2 ? testing::kGreenPaint : testing::kBluePaint});
            }
            drawEyes(canvas, 5.0F * std::sin(0.7F * static_cast<float>(f)));
            canvas.view();
            yuyv.push_back(canvas.yuyv());
        }
        for (int f = 0; f < kFrames; ++f) {
            FrameView v = canvas.view();
            v.plane[0] = yuyv[f].data();
            views.push_back(v);
        }

        for (int f = 0; f < 100; ++f) pipeline.process(views[f % kFrames], result);  // warm-up
        int lost_frames = 0;
        int eyes_found[2] = {0, 0};
        g_allocations = 0;
        g_armed = true;
        for (int f = 0; f < 1000; ++f) {
            FrameView v = views[f % kFrames];
            v.sequence = static_cast<std::uint64_t>(100 + f);
            v.timestamp_ns = static_cast<std::int64_t>(100 + f) * 33'333'333;
            pipeline.process(v, result);
            lost_frames += result.lost > 0 ? 1 : 0;
            for (int e = 0; e < 2; ++e) eyes_found[e] += result.eyes[e].found ? 1 : 0;
        }
        g_armed = false;
        EXPECT_EQ(g_allocations.load(), 0) << "filter " << static_cast<int>(filter);
        EXPECT_GE(lost_frames, 100) << "the lost/re-acquire path must be exercised";
        // The eyes are measured, and the one whose only anchor is covered is not, then.
        EXPECT_GT(eyes_found[0], 900);
        EXPECT_GT(eyes_found[1], 500);
        EXPECT_LT(eyes_found[1], 1000);
        EXPECT_TRUE(result.solved);
        for (const float c : result.eye_weights) EXPECT_TRUE(c >= 0.0F && c <= 1.0F);
        EXPECT_NE(result.eye_angles[0], 0.0F) << "the eyes were solved";
    }
}

TEST(HotPath, NoAllocationPerFrame) {
#ifdef FACEBOX_ASAN
    GTEST_SKIP() << "AddressSanitizer owns the allocator";
#endif
    expectNoAllocation(nullptr);
}

// The lens stage (cv::undistortPoints / cv::fisheye::undistortPoints into buffers reserved at
// construction, the hand-written forward model for the predictions) allocates nothing either.
TEST(HotPath, NoAllocationPerFrameWithALens) {
#ifdef FACEBOX_ASAN
    GTEST_SKIP() << "AddressSanitizer owns the allocator";
#endif
#ifndef FACEBOX_WITH_HAL_LENS
    GTEST_SKIP() << "built without hal/ (the pipeline-only cross build)";
#else
    // Mild, so that the test frames (drawn without a lens) still track and re-acquire.
    LensConfig pinhole;
    pinhole.fx = pinhole.fy = 900.0;
    pinhole.cx = 479.5;
    pinhole.cy = 319.5;
    pinhole.k1 = -0.02;
    pinhole.p1 = 0.0005;
    LensConfig fisheye = pinhole;
    fisheye.model = LensConfig::Model::Fisheye;
    fisheye.p1 = 0.0;
    fisheye.k1 = 0.01;
    for (const LensConfig& config : {pinhole, fisheye}) {
        OpenCvLens lens(config);
        SCOPED_TRACE(lensModelName(config.model));
        expectNoAllocation(&lens);
    }
#endif
}

// The eye measurement (pipeline/eyes.hpp) too: an eye drawn with the test frame's discs
// (sclera, iris, pupil, highlight) moving, and now and then no eye at all (the closed path).
TEST(HotPath, EyeMeasurementAllocatesNothing) {
#ifdef FACEBOX_ASAN
    GTEST_SKIP() << "AddressSanitizer owns the allocator";
#endif
    constexpr int kFrames = 16;
    testing::TestFrame canvas(320, 160);
    std::vector<std::vector<std::uint8_t>> yuyv;
    for (int f = 0; f < kFrames; ++f) {
        canvas.clear();
        if (f % 8 != 7) {
            const Vec2 c{160.0F + 6.0F * std::sin(0.7F * static_cast<float>(f)), 80.0F};
            canvas.draw({{160.0F, 80.0F}, 26.0, {235, 228, 222}});
            canvas.draw({c, 11.5, {95, 65, 45}});
            canvas.draw({c, 4.8, {22, 16, 16}});
            canvas.draw({c + Vec2{-2.5F, -3.0F}, 2.0, {250, 250, 245}});
        }
        canvas.view();
        yuyv.push_back(canvas.yuyv());
    }
    std::vector<FrameView> views;
    for (int f = 0; f < kFrames; ++f) {
        FrameView v = canvas.view();
        v.plane[0] = yuyv[f].data();
        views.push_back(v);
    }
    EyeMeasurer eye;
    const Rect window{100, 48, 220, 112};
    for (int f = 0; f < 32; ++f) eye.measure(views[f % kFrames], window);  // warm-up
    int found = 0;
    g_allocations = 0;
    g_armed = true;
    for (int f = 0; f < 1000; ++f) found += eye.measure(views[f % kFrames], window).found ? 1 : 0;
    g_armed = false;
    EXPECT_EQ(g_allocations.load(), 0);
    EXPECT_GT(found, 700) << "the measuring path must be exercised";
    EXPECT_LT(found, 1000) << "and the closed one";
}

// The per-frame timecode stamp (TimecodeClock::stamp, issue 14), from the clock and from LTC,
// while the clock's thread refreshes its offsets: arithmetic, nothing allocated.
TEST(HotPath, TimecodeStampAllocatesNothing) {
#ifdef FACEBOX_ASAN
    GTEST_SKIP() << "AddressSanitizer owns the allocator";
#endif
#ifndef FACEBOX_WITH_TIMECODE
    GTEST_SKIP() << "built without firmware-app/ (the pipeline-only cross build)";
#else
    TimecodeClock clock(30);
    LtcReference ltc;
    clock.setLtc(&ltc);
    const std::int64_t t0 = monotonicNowNs();
    std::int64_t sum = 0;
    g_allocations = 0;
    g_armed = true;
    for (int f = 0; f < 1000; ++f) {
        const std::int64_t t = t0 + static_cast<std::int64_t>(f) * 33'333'333;
        if (f == 500) ltc.publish(3600LL * 1'000'000'000 - t, t);  // LTC from here on
        sum += clock.stamp(t).frameOfDay();
    }
    g_armed = false;
    EXPECT_EQ(g_allocations.load(), 0);
    EXPECT_GT(sum, 0);
    EXPECT_EQ(clock.stamp(t0 + 500LL * 33'333'333).hours, 1) << "the LTC path was taken";
#endif
}

// The counter itself works (so a 0 above means something).
TEST(HotPath, CounterSeesAllocations) {
#ifdef FACEBOX_ASAN
    GTEST_SKIP() << "AddressSanitizer owns the allocator";
#endif
    g_allocations = 0;
    g_armed = true;
    auto* v = new std::vector<int>(100);
    void* p = std::malloc(64);
    g_armed = false;
    delete v;
    std::free(p);
    EXPECT_GE(g_allocations.load(), 3);
}

}  // namespace
}  // namespace facebox
