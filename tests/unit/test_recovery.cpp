// Recovery of lost markers (tracker.hpp, "Re-acquisition"): the model's prediction in a fast
// jaw drop, the one-to-one assignment of candidate dots, and the neighbour offset without a
// profile. Each scene is one the median-shift search it replaced could not recover.
#include <gtest/gtest.h>

#include <algorithm>

#include <cmath>
#include <memory>
#include <vector>

#include "pipeline/calibration.hpp"
#include "pipeline/pipeline.hpp"
#include "pipeline/tracker.hpp"
#include "test_frames.hpp"

namespace facebox {
namespace {

using testing::TestFrame;

testing::Rgb paint(MarkerColor c) {
    return c == MarkerColor::Blue ? testing::kBluePaint : testing::kGreenPaint;
}

float dist(Vec2 a, Vec2 b) { return std::hypot(a.x - b.x, a.y - b.y); }

// A face in two regions. Upper: six still brow and forehead dots. Lower: the jaw, where
// jawOpen moves cheeks 4 px, mouth corners 10 px, the lower lip 46 px and the chin 56 px
// (the proportions of a real jaw drop). 20 px windows.
struct JawFace {
    Layout layout;
    Profile profile;
    std::vector<Vec2> rest;
    std::vector<Vec2> open;  // the jawOpen pose's offset per marker

    JawFace() {
        layout.regions = {"upper", "lower"};
        auto add = [&](const char* name, Vec2 at, int region, Vec2 delta) {
            MarkerDef m;
            m.name = name;
            m.color = layout.markers.size() % 2 ? MarkerColor::Green : MarkerColor::Blue;
            m.at = at;
            m.window_w = m.window_h = 20;
            m.region = region;
            layout.markers.push_back(m);
            rest.push_back(at);
            open.push_back(delta);
        };
        for (int i = 0; i < 6; ++i) {
            add("brow", {60.0F + 40.0F * i, 40.0F + 10.0F * (i % 2)}, 0, {0, 0});
        }
        add("cheekL", {50, 140}, 1, {-1, 4});
        add("cheekR", {270, 140}, 1, {1, 4});
        add("cheekL2", {70, 175}, 1, {-1, 5});
        add("cheekR2", {250, 175}, 1, {1, 5});
        add("cornerL", {120, 190}, 1, {2, 10});
        add("cornerR", {200, 190}, 1, {-2, 10});
        add("lipL", {140, 205}, 1, {0, 45});
        add("lipC", {160, 208}, 1, {0, 46});
        add("lipR", {180, 205}, 1, {0, 45});
        add("chinL", {145, 240}, 1, {0, 56});
        add("chinR", {175, 240}, 1, {0, 56});
        layout.groups = {{"jaw", 1}};
        BlendshapeDef b;
        b.name = "jawOpen";
        b.group = 0;
        for (const MarkerDef& m : layout.markers) b.influence.push_back(m.region == 1 ? 1.0F : 0.0F);
        layout.blendshapes = {b};
        std::vector<Vec2> pose = rest;
        for (std::size_t i = 0; i < pose.size(); ++i) pose[i] = rest[i] + open[i];
        profile = makeProfile(layout, rest, {pose});
    }

    [[nodiscard]] std::vector<Vec2> at(float jaw) const {
        std::vector<Vec2> p = rest;
        for (std::size_t i = 0; i < p.size(); ++i) p[i] = rest[i] + jaw * open[i];
        return p;
    }
};

// jawOpen 0 -> 1 in two frames (the lower lip 23 px per frame, the chin 28), held, then shut
// in two: with the profile, the lip and chin dots are searched where the model puts them.
TEST(Recovery, ModelFindsTheLowerLipInAFastJawDrop) {
    const JawFace face;
    PipelineParams params;
    Pipeline pipeline(face.layout, params);
    pipeline.setProfile(std::make_shared<Profile>(face.profile), true);
    TestFrame f(320, 320);
    FrameResult out = pipeline.makeResult();
    std::vector<float> jaw;
    for (int i = 0; i < 5; ++i) jaw.push_back(0.0F);
    jaw.push_back(0.5F);
    for (int i = 0; i < 8; ++i) jaw.push_back(1.0F);
    jaw.push_back(0.5F);
    for (int i = 0; i < 5; ++i) jaw.push_back(0.0F);
    int lost = 0;
    float worst = 0.0F;
    std::uint64_t seq = 0;
    for (const float w : jaw) {
        const std::vector<Vec2> truth = face.at(w);
        f.clear();
        for (std::size_t i = 0; i < truth.size(); ++i) {
            f.draw({truth[i], 4.0, paint(face.layout.markers[i].color)});
        }
        pipeline.process(f.view(seq++), out);
        for (std::size_t i = 0; i < truth.size(); ++i) {
            if (out.markers[i].lost) {
                ++lost;
                continue;
            }
            worst = std::max(worst, dist(out.markers[i].pos, truth[i]));
        }
    }
    EXPECT_EQ(lost, 0);
    EXPECT_LT(worst, 0.2F);

    // The same footage without the model loses the lip while the jaw is held open: what the
    // model adds (a check that the scene is hard, not that recovery without it is broken).
    Tracker plain(face.layout, params.tracking);
    std::vector<MarkerObservation> obs(face.rest.size());
    int plain_lost = 0;
    for (const float w : jaw) {
        const std::vector<Vec2> truth = face.at(w);
        f.clear();
        for (std::size_t i = 0; i < truth.size(); ++i) {
            f.draw({truth[i], 4.0, paint(face.layout.markers[i].color)});
        }
        plain.track(f.view(), obs);
        for (const MarkerObservation& o : obs) plain_lost += o.lost ? 1 : 0;
    }
    EXPECT_GT(plain_lost, 0);
}

// The lower lip rolls 11 px further than the linear model says (jawOpen squared: a nonlinear
// face). It vanishes for a frame (the upper lip over it) and comes back beside a stray dot of
// its colour (a glint) where the model alone puts it: the search is centred on the model's
// prediction plus the offset the lip showed from it, so the lip takes its own dot.
TEST(Recovery, AMarkersOffsetFromTheModelCarriesIntoItsSearch) {
    JawFace face;
    const std::size_t lip = 13;  // lipC
    ASSERT_EQ(face.layout.markers[lip].name, "lipC");
    face.layout.markers[lip].window_w = face.layout.markers[lip].window_h = 48;
    PipelineParams params;
    Pipeline pipeline(face.layout, params);
    pipeline.setProfile(std::make_shared<Profile>(face.profile), true);
    TestFrame f(320, 340);
    FrameResult out = pipeline.makeResult();
    const auto truthAt = [&](float jaw) {
        std::vector<Vec2> p = face.at(jaw);
        p[lip].y += 11.0F * jaw * jaw;
        return p;
    };
    const Vec2 stray = face.at(1.0F)[lip];  // where the linear model puts the lip
    std::vector<float> jaw = {0, 0, 0, 0, 0, 0.5F, 1, 1, 1, 1};
    const std::size_t hidden = jaw.size();
    for (int i = 0; i < 5; ++i) jaw.push_back(1.0F);
    std::uint64_t seq = 0;
    for (std::size_t k = 0; k < jaw.size(); ++k) {
        const std::vector<Vec2> truth = truthAt(jaw[k]);
        f.clear();
        for (std::size_t i = 0; i < truth.size(); ++i) {
            if (i == lip && k == hidden) continue;
            f.draw({truth[i], 4.0, paint(face.layout.markers[i].color)});
        }
        if (k == hidden + 1) f.draw({stray, 4.0, paint(face.layout.markers[lip].color)});
        pipeline.process(f.view(seq++), out);
        if (k == hidden) {
            EXPECT_TRUE(out.markers[lip].lost);
        } else {
            ASSERT_FALSE(out.markers[lip].lost) << "frame " << k;
            EXPECT_LT(dist(out.markers[lip].pos, truth[lip]), 0.3F) << "frame " << k;
        }
    }
}

// Two lost dots of one colour, both inside both markers' search windows, with predictions
// that are off: nearest-first would give marker 0 the dot of marker 1 and leave 1 lost (or
// swap them). The assignment of least total squared distance keeps their order.
TEST(Recovery, TwoLostNeighboursNeverSwapOrShareADot) {
    Layout l;
    l.regions = {"all"};
    l.markers.push_back(MarkerDef{"a", MarkerColor::Blue, {100, 50}, 20, 20, 0});
    l.markers.push_back(MarkerDef{"b", MarkerColor::Blue, {130, 50}, 20, 20, 0});
    Tracker t(l, TrackingParams{});
    TestFrame f(240, 100);
    std::vector<MarkerObservation> out(2);
    f.draw({{100, 50}, 4.0, testing::kBluePaint});
    f.draw({{130, 50}, 4.0, testing::kBluePaint});
    t.track(f.view(), out);
    ASSERT_FALSE(out[0].lost);
    ASSERT_FALSE(out[1].lost);
    // Both jump beyond their windows: a to 82 (18 px from its prediction), b to 114 (16 px
    // from its own, but 14 px from a's).
    f.clear();
    f.draw({{82, 50}, 4.0, testing::kBluePaint});
    f.draw({{114, 50}, 4.0, testing::kBluePaint});
    t.follow(f.view(), out);
    ASSERT_TRUE(out[0].lost);
    ASSERT_TRUE(out[1].lost);
    const std::vector<Vec2> model = {{100, 50}, {130, 50}};
    t.recover(f.view(), model, out);
    EXPECT_FALSE(out[0].lost);
    EXPECT_FALSE(out[1].lost);
    EXPECT_NEAR(out[0].pos.x, 82.0F, 0.05F);
    EXPECT_NEAR(out[1].pos.x, 114.0F, 0.05F);
}

// A tracked marker whose window caught the wrong dot: the model says it should be far from
// where its motion took it; it searches there, and the dot the model points at wins.
TEST(Recovery, TrackedMarkerTheModelDisagreesWithMovesToTheRightDot) {
    Layout l;
    l.regions = {"all"};
    l.markers.push_back(MarkerDef{"a", MarkerColor::Blue, {100, 50}, 20, 20, 0});
    l.markers.push_back(MarkerDef{"b", MarkerColor::Blue, {100, 90}, 20, 20, 0});
    Tracker t(l, TrackingParams{});
    TestFrame f(200, 160);
    std::vector<MarkerObservation> out(2);
    f.draw({{100, 50}, 4.0, testing::kBluePaint});
    f.draw({{100, 90}, 4.0, testing::kBluePaint});
    t.track(f.view(), out);
    // a drops 34 px (past b's old place), b drops 34 px too: a's window, still at 50,
    // catches nothing; b's catches nothing either; a stray blue dot (a reflection) sits at
    // (100, 58) inside a's window.
    f.clear();
    f.draw({{100, 58}, 4.0, testing::kBluePaint});
    f.draw({{100, 84}, 4.0, testing::kBluePaint});
    f.draw({{100, 124}, 4.0, testing::kBluePaint});
    t.follow(f.view(), out);
    ASSERT_FALSE(out[0].lost);
    ASSERT_NEAR(out[0].pos.y, 58.0F, 0.1F);  // the wrong dot
    const std::vector<Vec2> model = {{100, 83}, {100, 123}};
    t.recover(f.view(), model, out);
    EXPECT_FALSE(out[0].lost);
    EXPECT_FALSE(out[1].lost);
    EXPECT_NEAR(out[0].pos.y, 84.0F, 0.1F);
    EXPECT_NEAR(out[1].pos.y, 124.0F, 0.1F);
}

// Three frames of every marker's dot at its rest place (radius px), so the tracker knows the
// dots' size.
void trackAtRest(Tracker& t, TestFrame& f, const Layout& l, std::vector<MarkerObservation>& out,
                 double radius = 5.0) {
    for (int i = 0; i < 3; ++i) {
        f.clear();
        for (const MarkerDef& m : l.markers) f.draw({m.at, radius, paint(m.color)});
        t.track(f.view(static_cast<std::uint64_t>(i)), out);
    }
}

// A lower-lip dot above a chin dot of the same colour, 30 px apart, 24 px windows; and three
// frames at rest so the tracker knows both dots' size.
Layout lipAndChin() {
    Layout l;
    l.regions = {"all"};
    l.markers.push_back(MarkerDef{"lip", MarkerColor::Green, {100, 40}, 24, 24, 0});
    l.markers.push_back(MarkerDef{"chin", MarkerColor::Green, {101, 70}, 24, 24, 0});
    return l;
}
void trackAtRest(Tracker& t, TestFrame& f, std::vector<MarkerObservation>& out) {
    trackAtRest(t, f, lipAndChin(), out);
}

// The lower lip's dot comes down onto the chin's in one frame, both seen at a slant (smaller
// than at rest: together less than 1.3 rest dots' mass). The chin's dot-sized window holds
// one dot's mass; the lost lip's dot is still split off the blob, since the halves lie
// farther apart than any one dot's could.
TEST(Recovery, ASmallerDotMergedIntoANeighboursBlobIsSplitOff) {
    Tracker t(lipAndChin(), TrackingParams{});
    TestFrame f(200, 120);
    std::vector<MarkerObservation> out(2);
    trackAtRest(t, f, out);
    f.clear();
    f.draw({{100, 62.5F}, 3.6, testing::kGreenPaint});
    f.draw({{101, 70}, 3.6, testing::kGreenPaint});
    t.follow(f.view(3), out);
    ASSERT_TRUE(out[0].lost);
    const std::vector<Vec2> model = {{100, 62}, {101, 70}};
    t.recover(f.view(3), model, out);
    ASSERT_FALSE(out[0].lost);
    ASSERT_FALSE(out[1].lost);
    EXPECT_NEAR(out[0].pos.y, 62.5F, 0.7F);
    EXPECT_NEAR(out[1].pos.y, 70.0F, 0.7F);
    EXPECT_NEAR(out[1].pos.x, 101.0F, 0.3F);
}

// One dot where two markers of one colour are expected (the lip's dot covers the chin's):
// it goes to the marker the model puts nearer, the other is lost.
TEST(Recovery, OneDotTwoClaimsGoesToTheMarkerTheModelPutsNearer) {
    for (const bool lip_in_front : {true, false}) {
        Tracker t(lipAndChin(), TrackingParams{});
        TestFrame f(200, 120);
        std::vector<MarkerObservation> out(2);
        trackAtRest(t, f, out);
        f.clear();
        f.draw({{101, 69}, 5.0, testing::kGreenPaint});
        t.follow(f.view(3), out);
        ASSERT_TRUE(out[0].lost);
        ASSERT_FALSE(out[1].lost) << "the chin's window holds the dot";
        const std::vector<Vec2> model = lip_in_front ? std::vector<Vec2>{{101, 69}, {101, 74}}
                                                     : std::vector<Vec2>{{100, 63}, {101, 69}};
        for (int i = 3; i < 6; ++i) {  // and it stays so
            if (i > 3) t.follow(f.view(i), out);
            t.recover(f.view(i), model, out);
            EXPECT_EQ(out[0].lost, !lip_in_front) << "frame " << i;
            EXPECT_EQ(out[1].lost, lip_in_front) << "frame " << i;
            const MarkerObservation& on = out[lip_in_front ? 0 : 1];
            EXPECT_NEAR(on.pos.y, 69.0F, 0.3F) << "frame " << i;
        }
    }
}

// One dot two markers claim, the model putting both within 1 px (squared) of it: the dot is the
// upper marker's (the lip's, above the chin at rest: the lower lip covers the chin's dot, not
// the other way round), whichever held it. Nearer by more than that, the model decides (the
// test above).
TEST(Recovery, OneDotTwoClaimsNearlyTiedGoesToTheUpperMarker) {
    for (const bool chin_holds : {true, false}) {
        Tracker t(lipAndChin(), TrackingParams{});
        TestFrame f(200, 120);
        std::vector<MarkerObservation> out(2);
        trackAtRest(t, f, out);
        const Vec2 dot = chin_holds ? Vec2{101, 69} : Vec2{100, 41};
        f.clear();
        f.draw({dot, 5.0, testing::kGreenPaint});
        t.follow(f.view(3), out);
        ASSERT_EQ(out[0].lost, chin_holds);
        ASSERT_EQ(out[1].lost, !chin_holds);
        // The lower marker's prediction a little nearer the dot than the upper one's.
        const std::vector<Vec2> model = {{dot.x, dot.y - 0.6F}, {dot.x, dot.y + 0.4F}};
        for (int i = 3; i < 6; ++i) {
            if (i > 3) t.follow(f.view(i), out);
            t.recover(f.view(i), model, out);
            EXPECT_FALSE(out[0].lost) << "frame " << i << (chin_holds ? ", chin held it" : "");
            EXPECT_TRUE(out[1].lost) << "frame " << i;
            EXPECT_NEAR(out[0].pos.y, dot.y, 0.3F) << "frame " << i;
        }
    }
}

// Tracked markers near another marker of their colour, tracked or lost where it was last
// seen, are contested (the pipeline solves its model prediction without them: which dot is
// whose is the question); a different colour, or far enough apart, is not.
TEST(Recovery, MarkersCloseToOneOfTheirColourAreContested) {
    Layout l;
    l.regions = {"all"};
    l.markers.push_back(MarkerDef{"a", MarkerColor::Green, {40, 40}, 24, 24, 0});
    l.markers.push_back(MarkerDef{"b", MarkerColor::Green, {40, 55}, 24, 24, 0});
    l.markers.push_back(MarkerDef{"c", MarkerColor::Blue, {55, 40}, 24, 24, 0});
    l.markers.push_back(MarkerDef{"d", MarkerColor::Green, {120, 40}, 24, 24, 0});
    Tracker t(l, TrackingParams{});
    TestFrame f(200, 120);
    std::vector<MarkerObservation> out(4);
    trackAtRest(t, f, l, out);
    EXPECT_TRUE(t.contested(0));
    EXPECT_TRUE(t.contested(1));
    EXPECT_FALSE(t.contested(2)) << "another colour";
    EXPECT_FALSE(t.contested(3)) << "80 px away";
    // b's dot gone (hidden behind a's, say): a stays contested while b is lost near it, the
    // lost b is not (it is out of the model's solve anyway).
    f.clear();
    for (const MarkerDef& m : l.markers) {
        if (m.name != "b") f.draw({m.at, 5.0, paint(m.color)});
    }
    t.track(f.view(3), out);
    ASSERT_TRUE(out[1].lost);
    EXPECT_TRUE(t.contested(0));
    EXPECT_FALSE(t.contested(1));
    EXPECT_FALSE(t.contested(3));
}

// A contested marker on the wrong dot, too near the model for the half-window test: the lip's
// dot has gone up out of its small window, a stray dot of its colour (a reflection) sits just
// below where it was, 18 px above the chin's. The lip is 22 px from the model's prediction
// (less than half its 64-px window), but that is over 3 dot radii and the chin is close: it
// searches, and its own dot, where the model puts it, wins.
TEST(Recovery, AContestedMarkerFarFromTheModelSearches) {
    Layout l;
    l.regions = {"all"};
    l.markers.push_back(MarkerDef{"lip", MarkerColor::Green, {100, 40}, 24, 64, 0});
    l.markers.push_back(MarkerDef{"chin", MarkerColor::Green, {100, 64}, 24, 64, 0});
    Tracker t(l, TrackingParams{});
    TestFrame f(200, 140);
    std::vector<MarkerObservation> out(2);
    trackAtRest(t, f, l, out);
    f.clear();
    f.draw({{100, 24}, 5.0, testing::kGreenPaint});  // the lip's dot
    f.draw({{100, 46}, 5.0, testing::kGreenPaint});  // the stray
    f.draw({{100, 64}, 5.0, testing::kGreenPaint});  // the chin's
    t.follow(f.view(3), out);
    ASSERT_FALSE(out[0].lost);
    ASSERT_NEAR(out[0].pos.y, 46.0F, 0.5F) << "the lip's window caught the stray";
    ASSERT_TRUE(t.contested(0));
    const std::vector<Vec2> model = {{100, 24}, {100, 64}};
    t.recover(f.view(3), model, out);
    EXPECT_FALSE(out[0].lost);
    EXPECT_NEAR(out[0].pos.y, 24.0F, 0.2F);
    EXPECT_FALSE(out[1].lost);
    EXPECT_NEAR(out[1].pos.y, 64.0F, 0.2F);
}

// A fast drop (the lip's dot 20 px down in a frame, past its small window) leaves the
// configured 110-px window holding the lip's dot and the chin's, 30 px apart, its centre of
// mass in the gap between them. No dot sits there: the lip is lost, not tracked on the gap,
// and found where the model puts it.
TEST(Recovery, ACentreBetweenTwoDotsIsNoDot) {
    Layout l;
    l.regions = {"all"};
    l.markers.push_back(MarkerDef{"lip", MarkerColor::Green, {100, 30}, 24, 110, 0});
    l.markers.push_back(MarkerDef{"chin", MarkerColor::Green, {100, 80}, 24, 24, 0});
    Tracker t(l, TrackingParams{});
    TestFrame f(200, 160);
    std::vector<MarkerObservation> out(2);
    trackAtRest(t, f, l, out);
    f.clear();
    f.draw({{100, 50}, 5.0, testing::kGreenPaint});
    f.draw({{100, 80}, 5.0, testing::kGreenPaint});
    t.follow(f.view(3), out);
    EXPECT_TRUE(out[0].lost);
    ASSERT_FALSE(out[1].lost);
    const std::vector<Vec2> model = {{100, 50}, {100, 80}};
    t.recover(f.view(3), model, out);
    ASSERT_FALSE(out[0].lost);
    EXPECT_NEAR(out[0].pos.y, 50.0F, 0.2F);
    EXPECT_NEAR(out[1].pos.y, 80.0F, 0.2F);
}

// Trusted (solved into the model's prediction): found near the motion prediction, and, with
// the thesis' acceleration term, near the prediction without it. A dot that starts moving
// (40, 40, 40, 50) is predicted at 70 with that term, 60 without: found at 70 it followed the
// overshoot only (a quarter of the 24-px window is 6 px), at 65 it is near both, and in a
// steady motion (40, 50, 60, 70) both predictions agree.
TEST(Recovery, AMarkerFoundOnlyWhereTheAccelerationPutItIsNotTrusted) {
    Layout l;
    l.regions = {"all"};
    l.markers.push_back(MarkerDef{"lip", MarkerColor::Green, {100, 40}, 24, 24, 0});
    const auto trustedAt = [&](std::vector<float> ys) {
        Tracker t(l, TrackingParams{});
        TestFrame f(200, 140);
        std::vector<MarkerObservation> out(1);
        for (std::size_t k = 0; k < ys.size(); ++k) {
            f.clear();
            f.draw({{100, ys[k]}, 5.0, testing::kGreenPaint});
            t.track(f.view(k), out);
            EXPECT_FALSE(out[0].lost);
            EXPECT_NEAR(out[0].pos.y, ys[k], 0.1F);
        }
        return t.trusted(0, out[0]);
    };
    EXPECT_FALSE(trustedAt({40, 40, 40, 50, 70}));
    EXPECT_TRUE(trustedAt({40, 40, 40, 50, 65}));
    EXPECT_TRUE(trustedAt({40, 50, 60, 70, 80}));
}

// A still dot jumps 28 px down (a fast jaw drop, the window's one pass a frame): its window
// misses it and catches a stray dot of its colour (a glint) 12 px from its prediction, more
// than a quarter of its 40-px window, so it is not trusted. 16 px from where the model puts
// the marker (less than half its window, more than 3 dot radii), it searches, and its own dot,
// where the model says, wins.
TEST(Recovery, AnUntrustedMarkerFarFromTheModelSearches) {
    Layout l;
    l.regions = {"all"};
    l.markers.push_back(MarkerDef{"lip", MarkerColor::Green, {100, 40}, 24, 40, 0});
    TrackingParams params;
    params.iterations = 1;
    Tracker t(l, params);
    TestFrame f(200, 160);
    std::vector<MarkerObservation> out(1);
    trackAtRest(t, f, l, out, 4.5);
    f.clear();
    f.draw({{100, 52}, 4.5, testing::kGreenPaint});  // the stray
    f.draw({{100, 68}, 4.5, testing::kGreenPaint});  // its dot
    t.follow(f.view(3), out);
    ASSERT_FALSE(out[0].lost);
    ASSERT_NEAR(out[0].pos.y, 52.0F, 0.3F) << "the window caught the stray";
    ASSERT_FALSE(t.trusted(0, out[0]));
    ASSERT_FALSE(t.contested(0));
    const std::vector<Vec2> model = {{100, 68}};
    t.recover(f.view(3), model, out);
    EXPECT_FALSE(out[0].lost);
    EXPECT_NEAR(out[0].pos.y, 68.0F, 0.2F);
}

// Whose dot is whose between two neighbours of one colour: the model's order when it predicts
// both (a lower lip curling down over the chin, seen from above, passes the chin's dot: the
// rest order is then wrong), the order against the rest pose (a above b) without one.
TEST(Recovery, NeighboursKeepTheModelsOrderElseTheRestOrder) {
    Layout l;
    l.regions = {"all"};
    l.markers.push_back(MarkerDef{"a", MarkerColor::Green, {100, 50}, 20, 20, 0});
    l.markers.push_back(MarkerDef{"b", MarkerColor::Green, {100, 80}, 20, 20, 0});
    Tracker t(l, TrackingParams{});
    TestFrame f(200, 160);
    std::vector<MarkerObservation> out(2);
    f.draw({{100, 50}, 5.0, testing::kGreenPaint});
    f.draw({{100, 80}, 5.0, testing::kGreenPaint});
    t.track(f.view(), out);
    // Both drop beyond their windows; the model puts a below b.
    f.clear();
    f.draw({{100, 105}, 5.0, testing::kGreenPaint});
    f.draw({{100, 135}, 5.0, testing::kGreenPaint});
    t.follow(f.view(1), out);
    ASSERT_TRUE(out[0].lost);
    ASSERT_TRUE(out[1].lost);
    const std::vector<Vec2> model = {{100, 136}, {100, 104}};
    t.recover(f.view(1), model, out);
    ASSERT_FALSE(out[0].lost);
    ASSERT_FALSE(out[1].lost);
    EXPECT_NEAR(out[0].pos.y, 135.0F, 0.1F) << "the model's order";
    EXPECT_NEAR(out[1].pos.y, 105.0F, 0.1F);
    // The same model again: kept (no swap back and forth).
    t.follow(f.view(2), out);
    t.recover(f.view(2), model, out);
    EXPECT_NEAR(out[0].pos.y, 135.0F, 0.1F);
    EXPECT_NEAR(out[1].pos.y, 105.0F, 0.1F);
    // No model (the profile cleared): a above b again, as at rest, and they follow their own
    // dots from there.
    t.track(f.view(3), out);
    EXPECT_NEAR(out[0].pos.y, 105.0F, 0.1F) << "the rest order";
    EXPECT_NEAR(out[1].pos.y, 135.0F, 0.1F);
    t.track(f.view(4), out);
    EXPECT_NEAR(out[0].pos.y, 105.0F, 0.1F);
    EXPECT_NEAR(out[1].pos.y, 135.0F, 0.1F);
}

// A jaw drop takes a dot below a neighbour that sat beside and above it at rest (a lower lip
// dot passing a jaw dot): their direction turned by about 90 degrees, which is not a swap.
TEST(Recovery, NeighboursThatTurnedASideAreNotSwapped) {
    Layout l;
    l.regions = {"all"};
    l.markers.push_back(MarkerDef{"lip", MarkerColor::Green, {80, 40}, 24, 40, 0});
    l.markers.push_back(MarkerDef{"jaw", MarkerColor::Green, {100, 80}, 24, 40, 0});
    Tracker t(l, TrackingParams{});
    TestFrame f(200, 160);
    std::vector<MarkerObservation> out(2);
    for (int i = 0; i <= 55; ++i) {
        const float lip_y = 40.0F + static_cast<float>(i);  // to 95: 15 px below the jaw's dot
        f.clear();
        f.draw({{80.0F, lip_y}, 5.0, testing::kGreenPaint});
        f.draw({{100.0F, 80.0F}, 5.0, testing::kGreenPaint});
        t.track(f.view(i), out);
        ASSERT_FALSE(out[0].lost) << "frame " << i;
        ASSERT_FALSE(out[1].lost) << "frame " << i;
        ASSERT_NEAR(out[0].pos.y, lip_y, 0.2F) << "frame " << i;
        ASSERT_NEAR(out[1].pos.x, 100.0F, 0.2F) << "frame " << i;
    }
}

// The lower lip's dot rolls onto the chin's (same colour): the two dots touch, then overlap
// (8 then 7 px apart, 10 px across). A centre of mass per window would put both between them,
// and then drop one as merged; resolved jointly, each stays on its own dot.
TEST(Recovery, TouchingDotsOfOneColourAreTrackedApart) {
    Tracker t(lipAndChin(), TrackingParams{});
    TestFrame f(200, 120);
    std::vector<MarkerObservation> out(2);
    for (int i = 0; i < 40; ++i) {
        const float lip_y = 40.0F + std::min(static_cast<float>(i), 23.0F);  // to 63: 7 px above
        f.clear();
        f.draw({{100.0F, lip_y}, 5.0, testing::kGreenPaint});
        f.draw({{101.0F, 70.0F}, 5.0, testing::kGreenPaint});
        t.track(f.view(i), out);
        ASSERT_FALSE(out[0].lost) << "frame " << i;
        ASSERT_FALSE(out[1].lost) << "frame " << i;
        // Overlapping discs' halves lean outward a little (docs in tracker.cpp).
        EXPECT_NEAR(out[0].pos.x, 100.0F, 0.6F) << "frame " << i;
        EXPECT_NEAR(out[0].pos.y, lip_y, 0.6F) << "frame " << i;
        EXPECT_NEAR(out[1].pos.x, 101.0F, 0.6F) << "frame " << i;
        EXPECT_NEAR(out[1].pos.y, 70.0F, 0.6F) << "frame " << i;
    }
    // The lip's dot now covers the chin's: one dot, one marker on it, the other lost.
    f.clear();
    f.draw({{101.0F, 69.5F}, 5.0, testing::kGreenPaint});
    for (int i = 40; i < 43; ++i) t.track(f.view(i), out);
    EXPECT_NE(out[0].lost, out[1].lost);
}

// Without a profile a lost marker follows its own region's tracked neighbours, not the median
// of the whole face: the jaw has dropped 36 px while five brow dots kept still.
TEST(Recovery, WithoutAModelALostMarkerFollowsItsRegionsNeighbours) {
    Layout l;
    l.regions = {"upper", "lower"};
    for (int i = 0; i < 5; ++i) {
        l.markers.push_back(MarkerDef{"brow", MarkerColor::Blue, {40.0F + 40.0F * i, 40}, 20, 20, 0});
    }
    l.markers.push_back(MarkerDef{"lip", MarkerColor::Green, {120, 150}, 20, 20, 1});
    l.markers.push_back(MarkerDef{"chinL", MarkerColor::Blue, {90, 170}, 20, 20, 1});
    l.markers.push_back(MarkerDef{"chinR", MarkerColor::Blue, {150, 170}, 20, 20, 1});
    Tracker t(l, TrackingParams{});
    TestFrame f(240, 260);
    std::vector<MarkerObservation> out(l.markers.size());
    const std::size_t lip = 5;
    auto show = [&](float drop, bool lip_visible) {
        f.clear();
        for (std::size_t i = 0; i < l.markers.size(); ++i) {
            if (i == lip && !lip_visible) continue;
            const Vec2 p = l.markers[i].at + Vec2{0, l.markers[i].region == 1 ? drop : 0.0F};
            f.draw({p, 4.0, paint(l.markers[i].color)});
        }
        t.track(f.view(), out);
    };
    show(0, true);
    show(0, false);  // the lip dot hidden (a hand), then the jaw drops slowly
    for (float d = 4; d <= 36; d += 4) show(d, false);
    ASSERT_TRUE(out[lip].lost);
    show(36, true);
    EXPECT_FALSE(out[lip].lost);
    EXPECT_NEAR(out[lip].pos.y, 186.0F, 0.1F);
    for (std::size_t i = 0; i < 5; ++i) EXPECT_NEAR(out[i].pos.y, 40.0F, 0.1F);
}

}  // namespace
}  // namespace facebox
