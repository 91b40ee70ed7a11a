// Calibration: region basis, quality report (condition, pairs, warnings), fingerprint, pose
// averaging and makeProfile's checks.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "pipeline/calibration.hpp"
#include "pipeline/error.hpp"
#include "pipeline/slip.hpp"

namespace facebox {
namespace {

MarkerDef marker(const std::string& name, int region) {
    MarkerDef m;
    m.name = name;
    m.region = region;
    return m;
}

// Two regions, markers interleaved: browL(upper) chin(lower) browR(upper) lipL lipR(lower).
Layout faceLayout() {
    Layout l;
    l.regions = {"upper", "lower"};
    l.markers = {marker("browL", 0), marker("chin", 1), marker("browR", 0), marker("lipL", 1),
                 marker("lipR", 1)};
    l.groups = {{"brows", 0}, {"jaw", 1}, {"smile", 1}};
    l.blendshapes = {{"browUp", 0, {1, 0, 1, 0, 0}},
                     {"jawOpen", 1, {0, 1, 0, 1, 1}},
                     {"mouthSmileLeft", 2, {0, 0.5F, 0, 1, 0}},
                     {"mouthSmileRight", 2, {0, 0.5F, 0, 0, 1}}};
    return l;
}

Profile faceProfile(const Layout& l) {
    const std::vector<Vec2> rest = {{100, 50}, {160, 200}, {220, 50}, {130, 170}, {190, 170}};
    std::vector<std::vector<Vec2>> poses(3, rest);
    poses[0][0] = {100, 45};
    poses[0][2] = {221, 44};
    poses[1][1] = {160, 208};
    poses[1][3] = {131, 173};
    poses[1][4] = {189, 173};
    poses[2][1] = {160, 198};
    poses[2][3] = {126, 168};
    poses[2][4] = {194, 167};
    return makeProfile(l, rest, poses);
}

// One region "mouth" of `markers` markers and one group + blendshape (influence 1) per entry,
// each given as the offsets of its pose from rest.
struct OneRegion {
    Layout layout;
    Profile profile;
    OneRegion(int markers, const std::vector<std::pair<std::string, std::vector<Vec2>>>& shapes) {
        layout.regions = {"mouth"};
        std::vector<Vec2> rest;
        for (int i = 0; i < markers; ++i) {
            std::string name = "m";  // not "m" + to_string(i): GCC 12 -Wrestrict false positive
            name += std::to_string(i);
            layout.markers.push_back(marker(name, 0));
            rest.push_back({100.0F + 20.0F * i, 100.0F});
        }
        std::vector<std::vector<Vec2>> poses;
        for (const auto& [name, offsets] : shapes) {
            layout.groups.push_back({name, 0});
            layout.blendshapes.push_back(
                {name, static_cast<int>(layout.groups.size()) - 1, std::vector<float>(markers, 1)});
            std::vector<Vec2> pose = rest;
            for (std::size_t i = 0; i < offsets.size(); ++i) pose[i] = rest[i] + offsets[i];
            poses.push_back(pose);
        }
        profile = makeProfile(layout, rest, poses);
    }
    [[nodiscard]] const QualityReport& quality() const { return profile.quality; }
};

std::string errorOf(const std::function<void()>& f) {
    try {
        f();
    } catch (const Error& e) {
        return e.what();
    }
    return "(no facebox::Error thrown)";
}

bool contains(const std::string& s, const std::string& part) {
    return s.find(part) != std::string::npos;
}

TEST(CalibrationTest, RegionBasisAppliesInfluencesInRegionOrder) {
    const Layout l = faceLayout();
    const Profile p = faceProfile(l);
    const Eigen::MatrixXd upper = regionBasis(l, p, 0);
    ASSERT_EQ(upper.rows(), 4);  // browL x, y, browR x, y
    ASSERT_EQ(upper.cols(), 1);
    EXPECT_EQ(upper.col(0), Eigen::Vector4d(0, -5, 1, -6));

    const Eigen::MatrixXd lower = regionBasis(l, p, 1);
    ASSERT_EQ(lower.rows(), 6);  // chin, lipL, lipR
    ASSERT_EQ(lower.cols(), 3);  // jawOpen, mouthSmileLeft, mouthSmileRight
    Eigen::MatrixXd expected(6, 3);
    expected << 0, 0, 0,  //
        8, -1, -1,        // chin y: smile's -2 times influence 0.5
        1, -4, 0,         // lipL only in mouthSmileLeft
        3, -2, 0,         //
        -1, 0, 4,         // lipR only in mouthSmileRight
        3, 0, -3;
    EXPECT_EQ(lower, expected);
}

TEST(CalibrationTest, RegionBasisRejectsAProfileOfAnotherLayout) {
    const Layout l = faceLayout();
    Profile p = faceProfile(l);
    p.rest.pop_back();
    EXPECT_THROW(regionBasis(l, p, 1), Error);
    p = faceProfile(l);
    p.poses.pop_back();
    EXPECT_THROW(regionBasis(l, p, 1), Error);
}

TEST(CalibrationTest, ConditionNumberAndSigmaMin) {
    const OneRegion r(2, {{"a", {{3, 0}}}, {"b", {{0, 0}, {0, 1}}}});
    ASSERT_EQ(r.quality().regions.size(), 1U);
    const RegionQuality& q = r.quality().regions[0];
    EXPECT_EQ(q.region, "mouth");
    EXPECT_EQ(q.markers, 2);
    EXPECT_EQ(q.blendshapes, 2);
    EXPECT_NEAR(q.condition, 3.0, 1e-12);
    EXPECT_NEAR(q.sigma_min, 1.0, 1e-12);
    EXPECT_TRUE(r.quality().pairs.empty());
    EXPECT_TRUE(r.quality().warnings.empty());
}

TEST(CalibrationTest, ParallelPairIsNamedAndWarned) {
    const OneRegion r(3, {{"mouthPucker", {{0, -4}, {0, 4}, {1, 0}}},
                          {"mouthFunnel", {{0.3F, -4}, {0, 4.5F}, {1, 0}}},
                          {"jawOpen", {{0, 0}, {0, 0}, {0, 9}}}});
    ASSERT_EQ(r.quality().pairs.size(), 1U);
    const BasisPair& pair = r.quality().pairs[0];
    EXPECT_EQ(pair.region, "mouth");
    EXPECT_EQ(pair.a, "mouthPucker");
    EXPECT_EQ(pair.b, "mouthFunnel");
    EXPECT_GT(pair.cosine, kPairCosineThreshold);
    EXPECT_FALSE(pair.opposing());
    char cos[16];
    std::snprintf(cos, sizeof cos, "%.2f", pair.cosine);
    ASSERT_EQ(r.quality().warnings.size(), 1U);
    EXPECT_EQ(r.quality().warnings[0],
              std::string("region \"mouth\": blendshapes \"mouthPucker\" and \"mouthFunnel\" are "
                          "nearly parallel (cos ") +
                  cos +
                  "): the solver cannot tell them apart; re-pose one of them more distinctly");
}

TEST(CalibrationTest, OpposingPairIsReportedButNotWarned) {
    const OneRegion r(2,
                      {{"jawLeft", {{-10, 0}, {-6, 1}}}, {"jawRight", {{10, 0.2F}, {6, -0.8F}}}});
    ASSERT_EQ(r.quality().pairs.size(), 1U);
    const BasisPair& pair = r.quality().pairs[0];
    EXPECT_EQ(pair.a, "jawLeft");
    EXPECT_EQ(pair.b, "jawRight");
    EXPECT_LT(pair.cosine, -kPairCosineThreshold);
    EXPECT_TRUE(pair.opposing());
    // The basis itself is poorly conditioned and says so; the solver's ridge handles it, so
    // there is no warning.
    EXPECT_GT(r.quality().regions[0].condition, 50.0);
    EXPECT_TRUE(r.quality().warnings.empty()) << r.quality().warnings[0];
}

TEST(CalibrationTest, TwinsOfOneGroupAreToldToUseDifferentInfluences) {
    Layout l;
    l.regions = {"mouth"};
    l.markers = {marker("lipL", 0), marker("lipR", 0)};
    l.groups = {{"smile", 0}};
    l.blendshapes = {{"mouthSmileLeft", 0, {1, 1}}, {"mouthSmileRight", 0, {1, 0.9F}}};
    const Profile p = makeProfile(l, {{100, 100}, {140, 100}}, {{{96, 97}, {144, 97}}});
    ASSERT_EQ(p.quality.pairs.size(), 1U);
    EXPECT_GT(p.quality.pairs[0].cosine, 0.95);
    ASSERT_FALSE(p.quality.warnings.empty());
    EXPECT_TRUE(contains(p.quality.warnings[0],
                         "both come from group \"smile\": give them "
                         "influences on different markers"))
        << p.quality.warnings[0];
}

TEST(CalibrationTest, BlendshapeThatDoesNotMoveIsWarned) {
    const OneRegion r(2, {{"browUp", {{0, -6}, {0, -6}}},
                          {"cheekPuff", {{0.2F, 0.1F}, {0, 0}}},  // tracker noise
                          {"noseSneer", {}}});                    // pose identical to rest
    const QualityReport& q = r.quality();
    ASSERT_EQ(q.warnings.size(), 2U);
    EXPECT_EQ(q.warnings[0],
              "region \"mouth\": blendshape \"cheekPuff\" barely moves its markers (largest "
              "offset 0.22 px): re-pose group \"cheekPuff\" or check its influences");
    EXPECT_TRUE(contains(q.warnings[1], "blendshape \"noseSneer\" barely moves"));
    EXPECT_TRUE(q.pairs.empty());                     // a still column has no meaningful direction
    EXPECT_TRUE(std::isinf(q.regions[0].condition));  // the report still tells the truth
}

TEST(CalibrationTest, IllConditionedAndSingularBasesAreWarned) {
    // No pair is close (cos 0.71), yet the third column is almost the sum of the others.
    const OneRegion ill(
        3, {{"a", {{10, 0}}}, {"b", {{0, 0}, {0, 10}}}, {"c", {{10, 0}, {0, 10}, {0, 0.01F}}}});
    EXPECT_TRUE(ill.quality().pairs.empty());
    EXPECT_GT(ill.quality().regions[0].condition, 1e3);
    EXPECT_FALSE(std::isinf(ill.quality().regions[0].condition));
    ASSERT_EQ(ill.quality().warnings.size(), 1U);
    EXPECT_TRUE(
        contains(ill.quality().warnings[0], "region \"mouth\": the basis is ill-conditioned"))
        << ill.quality().warnings[0];

    const OneRegion singular(
        3, {{"a", {{10, 0}}}, {"b", {{0, 0}, {0, 10}}}, {"c", {{10, 0}, {0, 10}}}});
    EXPECT_TRUE(std::isinf(singular.quality().regions[0].condition));
    ASSERT_EQ(singular.quality().warnings.size(), 1U);
    EXPECT_TRUE(contains(singular.quality().warnings[0], "the basis is singular"));

    // More blendshapes than coordinates can never be solved uniquely.
    const OneRegion wide(1, {{"a", {{10, 0}}}, {"b", {{0, 10}}}, {"c", {{7, 7}}}});
    EXPECT_TRUE(std::isinf(wide.quality().regions[0].condition));
    EXPECT_EQ(wide.quality().regions[0].sigma_min, 0.0);
}

TEST(CalibrationTest, FingerprintIsStable) {
    const Layout l = faceLayout();
    const std::string fp = layoutFingerprint(l);
    EXPECT_EQ(fp.size(), 16U);
    EXPECT_EQ(fp.find_first_not_of("0123456789abcdef"), std::string::npos);
    EXPECT_EQ(layoutFingerprint(faceLayout()), fp);
    // Pinned (FNV-1a 64 of the canonical text, cross-checked by hand): profiles on disk carry
    // this value; changing the canonical text orphans them.
    EXPECT_EQ(fp, "18126dfe74366bf6");
    // Not part of it: what may be tuned after calibrating.
    Layout tuned = l;
    tuned.markers[0].at = {12.0F, 34.0F};
    tuned.markers[0].window_w = 40;
    tuned.markers[1].color = MarkerColor::Green;
    EXPECT_EQ(layoutFingerprint(tuned), fp);
}

TEST(CalibrationTest, FingerprintChangesWithNamesAndInfluences) {
    const Layout base = faceLayout();
    const std::string fp = layoutFingerprint(base);
    std::vector<Layout> variants(8, base);
    variants[0].markers[1].name = "chin2";
    variants[1].regions[1] = "mouth";
    variants[2].groups[2].name = "grin";
    variants[3].blendshapes[3].name = "mouthSmileR";
    variants[4].blendshapes[2].influence[1] = 0.51F;
    variants[5].blendshapes[0].group = 1;
    variants[6].markers[4].region = 0;
    std::swap(variants[7].markers[3], variants[7].markers[4]);
    for (std::size_t i = 0; i < variants.size(); ++i) {
        EXPECT_NE(layoutFingerprint(variants[i]), fp) << "variant " << i;
    }
}

MarkerObservation seen(float x, float y) {
    return {{x, y}, 40.0F, false};
}
MarkerObservation lost(float x, float y) {
    return {{x, y}, 0.0F, true};
}

TEST(CalibrationTest, PoseAccumulatorSkipsLostFrames) {
    PoseAccumulator acc(3);
    const std::vector<MarkerObservation> frames[] = {
        {seen(10, 20), lost(999, 999), lost(5, 5)},
        {seen(12, 22), seen(30, 40), lost(5, 5)},
        {lost(-500, 0), seen(32, 44), lost(5, 5)},
        {seen(14, 24), lost(0, 0), lost(5, 5)},
    };
    for (const auto& f : frames) acc.add(f);
    EXPECT_EQ(acc.frames(), 4);
    EXPECT_EQ(acc.tracked(0), 3);
    EXPECT_EQ(acc.tracked(1), 2);
    EXPECT_EQ(acc.tracked(2), 0);
    const std::vector<Vec2> mean = acc.mean();
    ASSERT_EQ(mean.size(), 3U);
    EXPECT_FLOAT_EQ(mean[0].x, 12.0F);
    EXPECT_FLOAT_EQ(mean[0].y, 22.0F);
    EXPECT_FLOAT_EQ(mean[1].x, 31.0F);
    EXPECT_FLOAT_EQ(mean[1].y, 42.0F);
    EXPECT_TRUE(std::isnan(mean[2].x) && std::isnan(mean[2].y));
    acc.reset();
    EXPECT_EQ(acc.frames(), 0);
    EXPECT_EQ(acc.tracked(0), 0);
    EXPECT_TRUE(std::isnan(acc.mean()[0].x));
}

TEST(CalibrationTest, MakeProfileFillsNamesFingerprintAndQuality) {
    const Layout l = faceLayout();
    const Profile p = faceProfile(l);
    EXPECT_EQ(p.layout_fingerprint, layoutFingerprint(l));
    EXPECT_EQ(p.markers, (std::vector<std::string>{"browL", "chin", "browR", "lipL", "lipR"}));
    EXPECT_EQ(p.groups, (std::vector<std::string>{"brows", "jaw", "smile"}));
    EXPECT_EQ(p.rest.size(), 5U);
    EXPECT_EQ(p.poses.size(), 3U);
    ASSERT_EQ(p.quality.regions.size(), 2U);
    EXPECT_EQ(p.quality.regions[0].region, "upper");
    EXPECT_EQ(p.quality.regions[1].region, "lower");
    EXPECT_EQ(p.quality.regions[1].markers, 3);
    EXPECT_EQ(p.quality.regions[1].blendshapes, 3);
    EXPECT_GT(p.quality.regions[1].sigma_min, 1.0);
    EXPECT_TRUE(p.quality.warnings.empty());
}

TEST(CalibrationTest, MakeProfileRejectsBadInput) {
    const Layout l = faceLayout();
    const std::vector<Vec2> rest(5, Vec2{100, 100});
    const std::vector<std::vector<Vec2>> poses(3, std::vector<Vec2>(5, Vec2{101, 100}));
    const float nan = std::nanf("");

    EXPECT_TRUE(contains(errorOf([&] {
                             makeProfile(l, {rest.begin(), rest.end() - 1}, poses);
                         }),
                         "rest pose has 4 markers"));
    EXPECT_TRUE(contains(errorOf([&] {
                             makeProfile(l, rest, {poses[0], poses[1]});
                         }),
                         "2 poses for 3 groups"));
    auto short_pose = poses;
    short_pose[1].pop_back();
    EXPECT_TRUE(contains(errorOf([&] { makeProfile(l, rest, short_pose); }),
                         "pose of group \"jaw\" has 4 markers"));
    Layout bad_influence = l;
    bad_influence.blendshapes[2].influence.pop_back();
    EXPECT_TRUE(contains(errorOf([&] { makeProfile(bad_influence, rest, poses); }),
                         "blendshape \"mouthSmileLeft\" has 4 influences"));

    auto nan_rest = rest;
    nan_rest[3] = {nan, nan};
    EXPECT_TRUE(contains(errorOf([&] { makeProfile(l, nan_rest, poses); }),
                         "marker \"lipL\" was never tracked in the rest pose"));
    auto nan_pose = poses;
    nan_pose[2][4] = {nan, 3.0F};  // lipR is in the smile group's region
    EXPECT_TRUE(contains(errorOf([&] { makeProfile(l, rest, nan_pose); }),
                         "marker \"lipR\" was never tracked in the pose of group \"smile\""));
}

TEST(CalibrationTest, MakeProfileToleratesLostMarkersOutsideTheGroupsRegion) {
    // A brow marker lost while posing the jaw does not enter the jaw's basis.
    const Layout l = faceLayout();
    const std::vector<Vec2> rest(5, Vec2{100, 100});
    std::vector<std::vector<Vec2>> poses(3, std::vector<Vec2>(5, Vec2{101, 103}));
    poses[1][0] = {std::nanf(""), std::nanf("")};
    const Profile p = makeProfile(l, rest, poses);
    EXPECT_EQ(p.poses[1][0].x, rest[0].x);  // kept finite for the JSON file
    EXPECT_EQ(p.poses[1][0].y, rest[0].y);
    EXPECT_EQ(p.poses[1][1].y, 103.0F);
}

// A rigid marker a pose moves is named: it would read as helmet slip in that expression.
TEST(CalibrationTest, ARigidMarkerThatMovesIsWarned) {
    Layout l;
    l.regions = {"face"};
    l.markers = {{"forehead", MarkerColor::Blue, {100, 20}, 20, 20, 0},
                 {"nose", MarkerColor::Green, {100, 120}, 20, 20, 0},
                 {"brow", MarkerColor::Blue, {60, 40}, 20, 20, 0}};
    l.markers[0].rigid = true;
    l.markers[1].rigid = true;
    l.groups = {{"brows_up", 0}};
    l.blendshapes = {{"browInnerUp", 0, {1.0F, 1.0F, 1.0F}}};
    const std::vector<Vec2> rest = {{100, 20}, {100, 120}, {60, 40}};
    const Profile still = makeProfile(l, rest, {{{100, 20.5F}, {100, 120}, {60, 34}}});
    for (const std::string& w : still.quality.warnings) EXPECT_FALSE(contains(w, "rigid")) << w;
    const Profile moving = makeProfile(l, rest, {{{100, 17.6F}, {100, 120}, {60, 34}}});
    bool named = false;
    for (const std::string& w : moving.quality.warnings) {
        named = named || contains(w, "rigid marker \"forehead\" moves 2.4 px in pose \"brows_up\"");
    }
    EXPECT_TRUE(named);
}

// Poses are averaged without the helmet's slip: a pose seen through a camera that moved
// (rotated 2 degrees, shifted) after the rest pose is the same pose once the rigid markers'
// similarity is undone; a frame with no rigid marker tracked is added as it is.
TEST(CalibrationTest, PosesAreCapturedWithoutTheSlip) {
    const std::vector<Vec2> rest = {{100, 20}, {100, 120}, {60, 200}, {140, 210}};
    const std::vector<char> rigid = {1, 1, 0, 0};
    const std::vector<Vec2> pose = {{100, 20}, {100, 120}, {62, 230}, {139, 240}};
    Similarity slip;
    slip.angle = 0.035F;
    slip.shift = {6.0F, -3.0F};
    PoseAccumulator acc(rest.size());
    for (int k = 0; k < 3; ++k) {
        std::vector<MarkerObservation> frame(rest.size());
        for (std::size_t m = 0; m < rest.size(); ++m) {
            frame[m] = MarkerObservation{slip.apply(pose[m]), 1.0F, false};
        }
        acc.addWithoutSlip(frame, rest, rigid);
    }
    const std::vector<Vec2> mean = acc.mean();
    for (std::size_t m = 0; m < rest.size(); ++m) {
        EXPECT_NEAR(mean[m].x, pose[m].x, 1e-3) << m;
        EXPECT_NEAR(mean[m].y, pose[m].y, 1e-3) << m;
    }
    EXPECT_EQ(acc.frames(), 3);
    PoseAccumulator plain(rest.size());
    std::vector<MarkerObservation> frame(rest.size());
    for (std::size_t m = 0; m < rest.size(); ++m) frame[m] = MarkerObservation{pose[m], 1.0F, m >= 2 ? false : true};
    plain.addWithoutSlip(frame, rest, rigid);  // both rigid markers lost: nothing removed
    EXPECT_EQ(plain.tracked(0), 0);
    EXPECT_NEAR(plain.mean()[2].y, 230.0F, 1e-4);
}

}  // namespace
}  // namespace facebox
