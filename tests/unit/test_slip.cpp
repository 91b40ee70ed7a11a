// Helmet slip (slip.hpp): the similarity estimate, and a slipped helmet read as the same
// expression once the rigid markers' motion is removed before the solve.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <vector>

#include "pipeline/calibration.hpp"
#include "pipeline/pipeline.hpp"
#include "pipeline/slip.hpp"
#include "test_frames.hpp"

namespace facebox {
namespace {

using testing::TestFrame;

TEST(Slip, EstimateRecoversAKnownSimilarity) {
    Similarity truth;
    truth.scale = 1.02F;
    truth.angle = 0.035F;  // 2 degrees
    truth.shift = {7.5F, -4.0F};
    const std::vector<Vec2> from = {{100, 40}, {160, 30}, {220, 42}, {160, 90}};
    std::vector<Vec2> to;
    for (Vec2 p : from) to.push_back(truth.apply(p));
    const std::vector<char> all(from.size(), 1);
    const Similarity t = estimateSimilarity(from, to, all);
    EXPECT_EQ(t.markers, 4);
    EXPECT_NEAR(t.scale, truth.scale, 1e-5);
    EXPECT_NEAR(t.angle, truth.angle, 1e-5);
    EXPECT_NEAR(t.shift.x, truth.shift.x, 1e-3);
    EXPECT_NEAR(t.shift.y, truth.shift.y, 1e-3);
    for (std::size_t i = 0; i < from.size(); ++i) {
        const Vec2 back = t.undo(to[i]);
        EXPECT_NEAR(back.x, from[i].x, 1e-3);
        EXPECT_NEAR(back.y, from[i].y, 1e-3);
    }
    // Two markers: the rotation and the shift, not the scale (from two points it is mostly
    // their tracking noise).
    Similarity rigid = truth;
    rigid.scale = 1.0F;
    std::vector<Vec2> to_rigid;
    for (Vec2 p : from) to_rigid.push_back(rigid.apply(p));
    const std::vector<char> two = {1, 0, 1, 0};
    const Similarity s2 = estimateSimilarity(from, to_rigid, two);
    EXPECT_EQ(s2.markers, 2);
    EXPECT_FLOAT_EQ(s2.scale, 1.0F);
    EXPECT_NEAR(s2.angle, truth.angle, 1e-5);
    EXPECT_NEAR(s2.shift.x, truth.shift.x, 1e-3);
    EXPECT_NEAR(s2.shift.y, truth.shift.y, 1e-3);
    // One marker: a shift; none: the identity; unused markers do not count.
    const std::vector<char> one = {0, 1, 0, 0};
    const Similarity s1 = estimateSimilarity(from, to, one);
    EXPECT_EQ(s1.markers, 1);
    EXPECT_FLOAT_EQ(s1.scale, 1.0F);
    EXPECT_NEAR(s1.shift.x, to[1].x - from[1].x, 1e-4);
    const std::vector<char> none(from.size(), 0);
    const Similarity s0 = estimateSimilarity(from, to, none);
    EXPECT_EQ(s0.markers, 0);
    EXPECT_FLOAT_EQ(s0.shift.x, 0.0F);
}

// A face with a brow group and a jaw group; three rigid dots (nose bridge, two on the
// forehead's sides). The same expression seen through a helmet that slid 8 px and turned 2
// degrees reads as the same weights; without the rigid markers it reads as another expression.
struct SlipFace {
    Layout layout;
    Profile profile;
    std::vector<Vec2> rest;
    std::vector<Vec2> brow, jaw;  // each group's pose offset per marker

    explicit SlipFace(bool rigid) {
        layout.regions = {"upper", "lower"};
        auto add = [&](const char* name, Vec2 at, int region, Vec2 b, Vec2 j, bool fixed) {
            MarkerDef m;
            m.name = name;
            m.color = layout.markers.size() % 2 ? MarkerColor::Green : MarkerColor::Blue;
            m.at = at;
            m.window_w = m.window_h = 24;
            m.region = region;
            m.rigid = rigid && fixed;
            layout.markers.push_back(m);
            rest.push_back(at);
            brow.push_back(b);
            jaw.push_back(j);
        };
        add("foreheadL", {110, 50}, 0, {0, 0}, {0, 0}, true);
        add("foreheadR", {210, 50}, 0, {0, 0}, {0, 0}, true);
        add("noseBridge", {160, 110}, 0, {0, 0}, {0, 0}, true);
        add("browL1", {100, 90}, 0, {0, -8}, {0, 0}, false);
        add("browL2", {130, 84}, 0, {0, -9}, {0, 0}, false);
        add("browR2", {190, 84}, 0, {0, -9}, {0, 0}, false);
        add("browR1", {220, 90}, 0, {0, -8}, {0, 0}, false);
        add("cornerL", {125, 210}, 1, {0, 0}, {2, 9}, false);
        add("cornerR", {195, 210}, 1, {0, 0}, {-2, 9}, false);
        add("lipC", {160, 225}, 1, {0, 0}, {0, 30}, false);
        add("chinL", {140, 260}, 1, {0, 0}, {0, 38}, false);
        add("chinR", {180, 260}, 1, {0, 0}, {0, 38}, false);
        layout.groups = {{"brows", 0}, {"jaw", 1}};
        BlendshapeDef b{"browInnerUp", 0, {}};
        BlendshapeDef j{"jawOpen", 1, {}};
        for (const MarkerDef& m : layout.markers) {
            b.influence.push_back(m.region == 0 ? 1.0F : 0.0F);
            j.influence.push_back(m.region == 1 ? 1.0F : 0.0F);
        }
        layout.blendshapes = {b, j};
        std::vector<Vec2> pb = rest, pj = rest;
        for (std::size_t i = 0; i < rest.size(); ++i) {
            pb[i] = rest[i] + brow[i];
            pj[i] = rest[i] + jaw[i];
        }
        profile = makeProfile(layout, rest, {pb, pj});
    }

    [[nodiscard]] std::vector<Vec2> at(float wb, float wj, const Similarity& slip) const {
        std::vector<Vec2> p(rest.size());
        for (std::size_t i = 0; i < p.size(); ++i) p[i] = slip.apply(rest[i] + wb * brow[i] + wj * jaw[i]);
        return p;
    }
};

// Weights after a slow slip to (8 px, 2 degrees) about the frame's centre, held.
std::vector<float> weightsAfterSlip(const SlipFace& face, float dx, float deg, Similarity* seen) {
    PipelineParams params;
    Pipeline pipeline(face.layout, params);
    pipeline.setProfile(std::make_shared<Profile>(face.profile), true);
    TestFrame f(320, 320);
    FrameResult out = pipeline.makeResult();
    const Vec2 c{160, 160};
    for (int k = 0; k <= 40; ++k) {
        const float a = std::min(1.0F, static_cast<float>(k) / 30.0F);  // 30 frames to slip
        Similarity s;
        s.angle = a * deg * 0.017453293F;
        // Rotation about c, then the shift.
        const Vec2 rc = Similarity{1.0F, s.angle, {}, 0, {}}.apply(c);
        s.shift = Vec2{c.x - rc.x + a * dx, c.y - rc.y + a * 0.5F * dx};
        f.clear();
        const std::vector<Vec2> p = face.at(0.5F, 0.4F, s);
        for (std::size_t i = 0; i < p.size(); ++i) {
            f.draw({p[i], 4.0, face.layout.markers[i].color == MarkerColor::Blue ? testing::kBluePaint
                                                                                : testing::kGreenPaint});
        }
        pipeline.process(f.view(static_cast<std::uint64_t>(k)), out);
    }
    EXPECT_EQ(out.lost, 0);
    if (seen) *seen = out.slip;
    return out.weights;
}

TEST(Slip, ASlippedHelmetReadsAsTheSameExpression) {
    const SlipFace with(true);
    Similarity still, slipped;
    const std::vector<float> w0 = weightsAfterSlip(with, 0.0F, 0.0F, &still);
    const std::vector<float> w1 = weightsAfterSlip(with, 8.0F, 2.0F, &slipped);
    ASSERT_EQ(w0.size(), 2U);
    EXPECT_NEAR(w0[0], 0.5F, 0.02F);
    EXPECT_NEAR(w0[1], 0.4F, 0.02F);
    EXPECT_NEAR(w1[0], w0[0], 0.02F);
    EXPECT_NEAR(w1[1], w0[1], 0.02F);
    EXPECT_EQ(slipped.markers, 3);
    EXPECT_NEAR(slipped.angle * 57.29578F, 2.0F, 0.2F);
    EXPECT_NEAR(std::abs(still.angle), 0.0F, 0.002F);

    // The same footage without rigid markers: the slip reads as an expression.
    const SlipFace without(false);
    Similarity none;
    const std::vector<float> w2 = weightsAfterSlip(without, 8.0F, 2.0F, &none);
    EXPECT_EQ(none.markers, 0);
    EXPECT_GT(std::abs(w2[0] - w0[0]) + std::abs(w2[1] - w0[1]), 0.1F);
}

}  // namespace
}  // namespace facebox
