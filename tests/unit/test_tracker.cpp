// Tracker: sub-pixel accuracy, prediction modes, windows cut by the frame edge, lost flag,
// re-acquisition, and two markers never sharing one dot.
#include <gtest/gtest.h>

#include <cmath>

#include "pipeline/tracker.hpp"
#include "test_frames.hpp"

namespace facebox {
namespace {

using testing::Dot;
using testing::TestFrame;

Layout layoutOf(std::vector<std::pair<Vec2, MarkerColor>> markers, int window = 20) {
    Layout l;
    l.regions = {"all"};
    int i = 0;
    for (auto [at, color] : markers) {
        l.markers.push_back(MarkerDef{std::string("m").append(std::to_string(i++)), color, at, window, window, 0});
    }
    return l;
}

testing::Rgb paint(MarkerColor c) {
    return c == MarkerColor::Blue ? testing::kBluePaint : testing::kGreenPaint;
}

float dist(Vec2 a, Vec2 b) { return std::hypot(a.x - b.x, a.y - b.y); }

TEST(Tracker, StaticDotsSubPixel) {
    const Layout l = layoutOf({{{30.4F, 40.2F}, MarkerColor::Blue}, {{70.0F, 41.7F}, MarkerColor::Green}});
    Tracker t(l, TrackingParams{});
    TestFrame f(120, 80);
    f.draw({{31.3F, 39.6F}, 4.5, testing::kBluePaint});
    f.draw({{68.8F, 42.1F}, 4.5, testing::kGreenPaint});
    std::vector<MarkerObservation> out(2);
    t.track(f.view(), out);
    EXPECT_FALSE(out[0].lost);
    EXPECT_FALSE(out[1].lost);
    EXPECT_NEAR(out[0].pos.x, 31.3F, 0.1F);
    EXPECT_NEAR(out[0].pos.y, 39.6F, 0.1F);
    EXPECT_NEAR(out[1].pos.x, 68.8F, 0.1F);
    EXPECT_NEAR(out[1].pos.y, 42.1F, 0.1F);
}

// A dot accelerating to 14 px/frame with a 14 px window: without prediction the window
// falls behind and the dot is lost; velocity and acceleration prediction keep it.
TEST(Tracker, PredictionKeepsUpWithFastMotion) {
    for (Prediction p : {Prediction::None, Prediction::Velocity, Prediction::Acceleration}) {
        const Layout l = layoutOf({{{20.0F, 40.0F}, MarkerColor::Blue}}, 14);
        TrackingParams tp;
        tp.prediction = p;
        tp.reacquire_scale = 1.0F;  // no help from re-acquisition here
        Tracker t(l, tp);
        TestFrame f(400, 80);
        std::vector<MarkerObservation> out(1);
        double worst = 0;
        int lost = 0;
        for (int i = 0; i < 13; ++i) {
            const Vec2 truth{20.0F + 0.6F * static_cast<float>(i * i), 40.0F};
            f.clear();
            f.draw({truth, 4.0, testing::kBluePaint});
            t.track(f.view(i), out);
            worst = std::max<double>(worst, dist(out[0].pos, truth));
            lost += out[0].lost ? 1 : 0;
        }
        if (p == Prediction::None) {
            EXPECT_GT(lost, 0) << "a window left behind loses the dot";
        } else {
            EXPECT_EQ(lost, 0) << static_cast<int>(p);
            EXPECT_LT(worst, 0.1) << static_cast<int>(p);
        }
    }
}

// A dot half outside the search window: one pass is pulled toward the window centre, the
// second pass (window re-centred) recovers the true centre.
TEST(Tracker, SecondPassRemovesWindowCutBias) {
    for (int iterations : {1, 2}) {
        const Layout l = layoutOf({{{40.0F, 40.0F}, MarkerColor::Green}}, 16);
        TrackingParams tp;
        tp.prediction = Prediction::None;
        tp.iterations = iterations;
        tp.adaptive_windows = false;  // its dot-sized last pass would remove the bias too
        Tracker t(l, tp);
        TestFrame f(100, 80);
        f.draw({{46.0F, 40.0F}, 4.0, testing::kGreenPaint});
        std::vector<MarkerObservation> out(1);
        t.track(f.view(), out);
        ASSERT_FALSE(out[0].lost);
        if (iterations == 1) {
            EXPECT_LT(out[0].pos.x, 45.5F);
        } else {
            EXPECT_NEAR(out[0].pos.x, 46.0F, 0.05F);
        }
    }
}

TEST(Tracker, WindowClippedAtFrameEdge) {
    const Layout l = layoutOf({{{1.0F, 2.0F}, MarkerColor::Blue}, {{62.0F, 46.0F}, MarkerColor::Blue}});
    Tracker t(l, TrackingParams{});
    TestFrame f(64, 48);
    f.draw({{2.0F, 3.0F}, 4.0, testing::kBluePaint});
    f.draw({{61.0F, 45.0F}, 4.0, testing::kBluePaint});
    std::vector<MarkerObservation> out(2);
    t.track(f.view(), out);
    for (const auto& o : out) {
        ASSERT_FALSE(o.lost);
        EXPECT_GE(o.pos.x, 0.0F);
        EXPECT_LE(o.pos.x, 63.0F);
        EXPECT_GE(o.pos.y, 0.0F);
        EXPECT_LE(o.pos.y, 47.0F);
    }
    // Cut by the frame edge, the visible part's centre is inward of the true centre.
    EXPECT_GT(out[0].pos.x, 2.0F);
    EXPECT_LT(out[1].pos.x, 61.0F);
}

// A centre far outside the frame (a corrupt profile's rest of 2147483647) clamps in 64-bit
// arithmetic: an empty window at the edge, never a signed overflow.
TEST(Tracker, CentredWindowClampsHugeCentres) {
    const Rect far = centredWindow({2147483647.0F, 3.0e38F}, 28, 28, 64, 48);
    EXPECT_TRUE(far.empty());
    EXPECT_EQ(far.x0, 64);
    EXPECT_EQ(far.y1, 48);
    const Rect below = centredWindow({-3.0e38F, -2147483648.0F}, 28, 28, 64, 48);
    EXPECT_TRUE(below.empty());
    EXPECT_EQ(below.x1, 0);
    EXPECT_TRUE(centredWindow({NAN, 10.0F}, 28, 28, 64, 48).empty());
    const Rect inside = centredWindow({10.0F, 10.0F}, 4, 4, 64, 48);
    EXPECT_EQ(inside.x0, 9);
    EXPECT_EQ(inside.x1, 13);
}

TEST(Tracker, ReacquireFromAHugeRestPositionIsSafe) {
    Layout l = layoutOf({{{40.0F, 40.0F}, MarkerColor::Blue}});
    Tracker t(l, TrackingParams{});
    const std::vector<Vec2> start = {{2147483647.0F, 2147483647.0F}};
    t.reset(start);
    TestFrame f(200, 100);
    f.draw({{40.0F, 40.0F}, 4.0, testing::kBluePaint});
    std::vector<MarkerObservation> out(1);
    for (int i = 0; i < 3; ++i) t.track(f.view(), out);
    SUCCEED();
}

TEST(Tracker, LostHoldsPositionThenReacquires) {
    const Layout l = layoutOf({{{40.0F, 40.0F}, MarkerColor::Blue},
                               {{80.0F, 40.0F}, MarkerColor::Green},
                               {{120.0F, 40.0F}, MarkerColor::Blue}});
    Tracker t(l, TrackingParams{});
    TestFrame f(200, 100);
    std::vector<MarkerObservation> out(3);
    auto frame = [&](Vec2 a, bool show_a) {
        f.clear();
        if (show_a) f.draw({a, 4.0, testing::kBluePaint});
        f.draw({{80.0F, 40.0F}, 4.0, testing::kGreenPaint});
        f.draw({{120.0F, 40.0F}, 4.0, testing::kBluePaint});
        t.track(f.view(), out);
    };
    frame({41.0F, 40.0F}, true);
    ASSERT_FALSE(out[0].lost);
    frame({41.0F, 40.0F}, false);  // covered (a hand, a blink of the light)
    EXPECT_TRUE(out[0].lost);
    EXPECT_NEAR(out[0].pos.x, 41.0F, 0.05F);
    EXPECT_FALSE(out[1].lost);
    frame({41.0F, 40.0F}, false);
    EXPECT_EQ(t.lostFrames(0), 2);
    // Comes back 22 px away: outside its own window, inside the re-acquisition area.
    frame({41.0F, 62.0F}, true);
    EXPECT_FALSE(out[0].lost);
    EXPECT_NEAR(out[0].pos.y, 62.0F, 0.05F);
    EXPECT_EQ(t.lostFrames(0), 0);
}

// After a jump the lost marker must not take the dot of a tracked neighbour of its colour.
TEST(Tracker, ReacquisitionIgnoresClaimedNeighbour) {
    const Layout l = layoutOf({{{40.0F, 40.0F}, MarkerColor::Blue}, {{70.0F, 40.0F}, MarkerColor::Blue}});
    Tracker t(l, TrackingParams{});
    TestFrame f(160, 100);
    std::vector<MarkerObservation> out(2);
    f.draw({{40.0F, 40.0F}, 4.0, testing::kBluePaint});
    f.draw({{70.0F, 40.0F}, 4.0, testing::kBluePaint});
    t.track(f.view(), out);
    f.clear();
    f.draw({{70.0F, 40.0F}, 4.0, testing::kBluePaint});  // marker 0's dot gone
    t.track(f.view(), out);
    EXPECT_TRUE(out[0].lost);
    EXPECT_FALSE(out[1].lost);
    EXPECT_NEAR(out[1].pos.x, 70.0F, 0.05F);
    f.draw({{40.0F, 65.0F}, 4.0, testing::kBluePaint});  // marker 0's dot returns elsewhere
    t.track(f.view(), out);
    EXPECT_FALSE(out[0].lost);
    EXPECT_NEAR(out[0].pos.x, 40.0F, 0.05F);
    EXPECT_NEAR(out[0].pos.y, 65.0F, 0.1F);
    EXPECT_NEAR(out[1].pos.x, 70.0F, 0.05F);
}

// The whole face jumps (helmet knocked) beyond every window: all markers come back.
TEST(Tracker, RecoversFromGlobalJump) {
    std::vector<std::pair<Vec2, MarkerColor>> pts;
    for (int i = 0; i < 6; ++i) {
        pts.push_back({{40.0F + 30.0F * i, 50.0F}, i % 2 ? MarkerColor::Green : MarkerColor::Blue});
    }
    const Layout l = layoutOf(pts);
    Tracker t(l, TrackingParams{});
    TestFrame f(300, 120);
    std::vector<MarkerObservation> out(pts.size());
    auto show = [&](Vec2 shift) {
        f.clear();
        for (auto [p, c] : pts) f.draw({p + shift, 4.0, paint(c)});
        t.track(f.view(), out);
    };
    show({0, 0});
    show({24, 14});  // beyond the 20 px windows
    show({24, 14});
    for (std::size_t i = 0; i < pts.size(); ++i) {
        EXPECT_FALSE(out[i].lost) << i;
        EXPECT_NEAR(out[i].pos.x, pts[i].first.x + 24, 0.05F) << i;
        EXPECT_NEAR(out[i].pos.y, pts[i].first.y + 14, 0.05F) << i;
    }
}

// Two markers of one colour whose windows both catch one dot: only one keeps it.
TEST(Tracker, TwoMarkersNeverShareADot) {
    const Layout l = layoutOf({{{40.0F, 40.0F}, MarkerColor::Blue}, {{52.0F, 40.0F}, MarkerColor::Blue}}, 30);
    TrackingParams tp;
    tp.reacquire_scale = 1.0F;
    Tracker t(l, tp);
    TestFrame f(120, 80);
    f.draw({{41.0F, 40.0F}, 4.0, testing::kBluePaint});  // only marker 0's dot is painted
    std::vector<MarkerObservation> out(2);
    t.track(f.view(), out);
    t.track(f.view(), out);
    EXPECT_FALSE(out[0].lost);
    EXPECT_NEAR(out[0].pos.x, 41.0F, 0.05F);
    EXPECT_TRUE(out[1].lost);
}

TEST(Tracker, MassBelowMinimumIsLost) {
    const Layout l = layoutOf({{{40.0F, 40.0F}, MarkerColor::Blue}});
    Tracker t(l, TrackingParams{});
    TestFrame f(80, 80);
    f.draw({{40.0F, 40.0F}, 0.6, testing::kBluePaint});  // a speck, not a dot
    std::vector<MarkerObservation> out(1);
    t.track(f.view(), out);
    EXPECT_TRUE(out[0].lost);
}

// Another dot of the same colour inside a tall window (a lower-lip dot curling down toward the
// chin dot below it): the configured window's centre of mass lies between the two, the
// adaptive window's last, dot-sized pass finds the marker's own dot.
TEST(Tracker, AdaptiveWindowIsNotPulledByANeighbourDot) {
    for (bool adaptive : {false, true}) {
        const Layout l = layoutOf({{{40.0F, 40.0F}, MarkerColor::Green}}, 44);
        TrackingParams tp;
        tp.adaptive_windows = adaptive;
        Tracker t(l, tp);
        TestFrame f(100, 100);
        f.draw({{40.3F, 40.2F}, 5.0, testing::kGreenPaint});
        f.draw({{40.0F, 54.5F}, 5.0, testing::kGreenPaint});  // 14 px below: inside the window
        std::vector<MarkerObservation> out(1);
        for (int i = 0; i < 5; ++i) t.track(f.view(i), out);
        ASSERT_FALSE(out[0].lost);
        if (adaptive) {
            EXPECT_NEAR(out[0].pos.x, 40.3F, 0.1F);
            EXPECT_NEAR(out[0].pos.y, 40.2F, 0.1F);
        } else {
            EXPECT_GT(out[0].pos.y, 45.0F) << "the configured window averages both dots";
        }
    }
}

// Four blue markers 40 px apart on a row at y = 40 (x = 30, 70, 110, 150), 32-px windows.
Layout fourBlueInARow() {
    std::vector<std::pair<Vec2, MarkerColor>> at;
    for (int k = 0; k < 4; ++k) at.push_back({{30.0F + 40.0F * k, 40.0F}, MarkerColor::Blue});
    return layoutOf(at, 32);
}

// Steady tracking reads far less than the configured windows, with the same accuracy.
TEST(Tracker, AdaptiveWindowsReadLessWhenSteady) {
    const Layout l = fourBlueInARow();
    Tracker t(l, TrackingParams{});
    TestFrame f(200, 80);
    std::vector<MarkerObservation> out(4);
    const std::uint64_t configured = 4ULL * 32 * 32 * 2;  // YUYV bytes of the four windows
    for (int i = 0; i < 20; ++i) {
        f.clear();
        const float dx = 0.3F * static_cast<float>(i);
        for (int k = 0; k < 4; ++k) f.draw({{30.0F + 40.0F * k + dx, 40.0F}, 5.0, testing::kBluePaint});
        t.track(f.view(i), out);
        for (int k = 0; k < 4; ++k) {
            ASSERT_FALSE(out[k].lost);
            EXPECT_NEAR(out[k].pos.x, 30.0F + 40.0F * k + dx, 0.1F) << "frame " << i;
        }
        if (i >= 5) {
            EXPECT_LT(t.bytesRead(), configured / 2) << "frame " << i;
        }
    }
}

// The windows the tracker lists as read (what `facebox bench` times its floor on) are every
// byte it counts, inside the frame, and in steady tracking one window a marker around its dot;
// a lost marker's search adds its widened window, band by band.
TEST(Tracker, ListsTheWindowsItReads) {
    const Layout l = fourBlueInARow();
    Tracker t(l, TrackingParams{});
    TestFrame f(200, 80);
    std::vector<MarkerObservation> out(4);
    const auto listed = [&] {
        std::uint64_t bytes = 0;
        for (const Rect& r : t.windowsRead()) {
            EXPECT_TRUE(r.x0 >= 0 && r.y0 >= 0 && r.x1 <= 200 && r.y1 <= 80 && !r.empty());
            bytes += 2ULL * static_cast<std::uint64_t>(r.width() * r.height());
        }
        return bytes;
    };
    for (int i = 0; i < 12; ++i) {
        f.clear();
        const float dx = 0.3F * static_cast<float>(i);
        // The last dot is wiped from frame 8 on: its marker is lost and searches.
        for (int k = 0; k < (i >= 8 ? 3 : 4); ++k) {
            f.draw({{30.0F + 40.0F * k + dx, 40.0F}, 5.0, testing::kBluePaint});
        }
        t.track(f.view(i), out);
        EXPECT_EQ(t.windowsDropped(), 0U);
        EXPECT_EQ(listed(), t.bytesRead()) << "frame " << i;
        if (i >= 5 && i < 8) {
            ASSERT_EQ(t.windowsRead().size(), 4U) << "frame " << i;
            for (int k = 0; k < 4; ++k) {
                const Rect& r = t.windowsRead()[static_cast<std::size_t>(k)];
                const float x = 30.0F + 40.0F * k + dx;
                EXPECT_TRUE(r.x0 < x && x < r.x1 && r.y0 < 40.0F && 40.0F < r.y1) << "marker " << k;
            }
        }
        if (i == 8) {
            ASSERT_TRUE(out[3].lost);
            EXPECT_GT(t.windowsRead().size(), 5U) << "the lost marker's search is listed";
        }
    }
}

// A dot at rest for a while (windows shrunk to it) that suddenly jumps by more than the
// shrunk window but less than the configured one: found again in the configured window.
TEST(Tracker, AdaptiveWindowGrowsBackForASuddenJump) {
    const Layout l = layoutOf({{{40.0F, 40.0F}, MarkerColor::Blue}}, 32);
    TrackingParams tp;
    tp.reacquire_scale = 1.0F;  // no help from re-acquisition here
    Tracker t(l, tp);
    TestFrame f(100, 80);
    std::vector<MarkerObservation> out(1);
    for (int i = 0; i < 11; ++i) {
        const Vec2 truth = i < 10 ? Vec2{40.0F, 40.0F} : Vec2{51.0F, 45.0F};
        f.clear();
        f.draw({truth, 5.0, testing::kBluePaint});
        t.track(f.view(i), out);
        ASSERT_FALSE(out[0].lost) << "frame " << i;
        EXPECT_NEAR(out[0].pos.x, truth.x, 0.1F) << "frame " << i;
        EXPECT_NEAR(out[0].pos.y, truth.y, 0.1F) << "frame " << i;
    }
}

}  // namespace
}  // namespace facebox
