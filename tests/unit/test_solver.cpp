// BlendshapeSolver: exact recovery, ridge bias, clamping, residuals, lost markers, regions.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <vector>

#include "pipeline/calibration.hpp"
#include "pipeline/solver.hpp"

namespace facebox {
namespace {

// Two regions with interleaved markers. Offsets are small integers and weights dyadic, so
// positions built from them are exact in float.
//   upper: browL(0), browR(2);        blendshape browUp (group brows)
//   lower: chin(1), lipL(3), lipR(4); jawOpen (group jaw), mouthSmileLeft/Right (group smile,
//          each one lip corner plus half the chin)
struct Face {
    Layout layout;
    Profile profile;

    Face() {
        layout.regions = {"upper", "lower"};
        const char* names[] = {"browL", "chin", "browR", "lipL", "lipR"};
        const int regions[] = {0, 1, 0, 1, 1};
        for (int i = 0; i < 5; ++i) {
            MarkerDef m;
            m.name = names[i];
            m.region = regions[i];
            layout.markers.push_back(m);
        }
        layout.groups = {{"brows", 0}, {"jaw", 1}, {"smile", 1}};
        layout.blendshapes = {{"browUp", 0, {1, 0, 1, 0, 0}},
                              {"jawOpen", 1, {0, 1, 1, 1, 1}},
                              {"mouthSmileLeft", 2, {0, 0.5F, 0, 1, 0}},
                              {"mouthSmileRight", 2, {0, 0.5F, 0, 0, 1}}};
        std::vector<Vec2> rest = {{100, 50}, {160, 200}, {220, 50}, {130, 170}, {190, 170}};
        auto moved = [&](std::vector<Vec2> delta) {
            for (std::size_t i = 0; i < delta.size(); ++i) delta[i] = rest[i] + delta[i];
            return delta;
        };
        std::vector<std::vector<Vec2>> poses = {
            moved({{0, -5}, {0, 0}, {0, -5}, {0, 0}, {0, 0}}),
            moved({{0, 0}, {0, 8}, {0, 0}, {0, 3}, {0, 3}}),
            moved({{0, 0}, {0, -1}, {0, 0}, {-4, -2}, {4, -2}})};
        profile = makeProfile(layout, rest, poses);
    }

    // rest + B w, with w in layout blendshape order.
    [[nodiscard]] std::vector<Vec2> positions(const std::vector<double>& w) const {
        std::vector<Vec2> p = profile.rest;
        for (std::size_t j = 0; j < w.size(); ++j) {
            const BlendshapeDef& b = layout.blendshapes[j];
            for (std::size_t m = 0; m < p.size(); ++m) {
                const Vec2 d = profile.poses[b.group][m] - profile.rest[m];
                const auto s = static_cast<float>(w[j] * b.influence[m]);
                p[m] = p[m] + s * d;
            }
        }
        return p;
    }
};

SolverParams ridge(double r) {
    SolverParams p;
    p.regularization = r;
    return p;
}

struct Output {
    std::vector<float> weights = std::vector<float>(4, -1.0F);
    std::vector<float> residuals = std::vector<float>(2, -1.0F);
};

Output run(BlendshapeSolver& solver, const std::vector<Vec2>& positions,
           const std::vector<MarkerObservation>& observations = {}) {
    Output out;
    solver.solve(positions, observations, out.weights, out.residuals);
    return out;
}

std::vector<MarkerObservation> tracked(const std::vector<Vec2>& positions) {
    std::vector<MarkerObservation> obs(positions.size());
    for (std::size_t i = 0; i < positions.size(); ++i) obs[i] = {positions[i], 50.0F, false};
    return obs;
}

TEST(SolverTest, RecoversKnownWeightsExactlyWithoutRidge) {
    const Face face;
    BlendshapeSolver solver(face.layout, ridge(0.0), face.profile);
    EXPECT_EQ(solver.regionCount(), 2U);
    const std::vector<double> w = {0.75, 0.25, 0.5, 0.125};
    const std::vector<Vec2> p = face.positions(w);
    const Output out = run(solver, p, tracked(p));
    for (int j = 0; j < 4; ++j) EXPECT_NEAR(out.weights[j], w[j], 1e-6) << j;
    EXPECT_NEAR(out.residuals[0], 0.0F, 1e-6);
    EXPECT_NEAR(out.residuals[1], 0.0F, 1e-6);
}

TEST(SolverTest, DefaultRidgeShrinksWeightsOnlySlightly) {
    const Face face;
    BlendshapeSolver solver(face.layout, SolverParams{}, face.profile);
    const std::vector<double> w = {0.75, 0.25, 0.5, 0.125};
    const Output out = run(solver, face.positions(w));
    for (int j = 0; j < 4; ++j) {
        EXPECT_NEAR(out.weights[j], w[j], 0.01) << j;
        EXPECT_NE(out.weights[j], static_cast<float>(w[j])) << "ridge had no effect on " << j;
    }
}

TEST(SolverTest, ClampsToTheUnitRangeAndKeepsTheRawResidual) {
    const Face face;
    BlendshapeSolver solver(face.layout, ridge(0.0), face.profile);
    // An overshoot of jawOpen fits exactly with w = 1.5: clamped output, zero residual.
    const Output over = run(solver, face.positions({1.5, 1.5, 0.0, 0.0}));
    EXPECT_EQ(over.weights[0], 1.0F);
    EXPECT_EQ(over.weights[1], 1.0F);
    EXPECT_EQ(over.weights[2], 0.0F);
    EXPECT_EQ(over.weights[3], 0.0F);
    EXPECT_NEAR(over.residuals[0], 0.0F, 1e-6);
    EXPECT_NEAR(over.residuals[1], 0.0F, 1e-6);
    // Brows pushed down (negative browUp): weight 0, the whole motion is residual.
    const Output under = run(solver, face.positions({-0.5, 0.0, 0.0, 0.0}));
    EXPECT_EQ(under.weights[0], 0.0F);
    EXPECT_NEAR(under.residuals[0], std::sqrt(2 * 2.5 * 2.5 / 4.0), 1e-6);
}

TEST(SolverTest, ReportsTheRmsOfMotionOutsideTheBasis) {
    const Face face;
    BlendshapeSolver solver(face.layout, ridge(0.0), face.profile);
    const std::vector<double> w = {0.5, 0.5, 0.25, 0.75};
    std::vector<Vec2> p = face.positions(w);
    // A perturbation orthogonal to the lower basis leaves the weights and is all residual.
    const Eigen::MatrixXd B = regionBasis(face.layout, face.profile, 1);
    const Eigen::HouseholderQR<Eigen::MatrixXd> qr(B);
    const Eigen::MatrixXd Q = qr.householderQ() * Eigen::MatrixXd::Identity(6, 3);
    Eigen::VectorXd e(6);
    e << 1.0, -2.0, 0.5, 3.0, -1.0, 0.25;
    const Eigen::VectorXd perp = e - Q * (Q.transpose() * e);
    const int lower[] = {1, 3, 4};
    for (Eigen::Index i = 0; i < 3; ++i) {
        p[lower[i]].x += static_cast<float>(perp(2 * i));
        p[lower[i]].y += static_cast<float>(perp(2 * i + 1));
    }
    const Output out = run(solver, p);
    EXPECT_NEAR(out.residuals[1], perp.norm() / std::sqrt(6.0), 1e-4);
    EXPECT_NEAR(out.residuals[0], 0.0F, 1e-6);
    for (int j = 0; j < 4; ++j) EXPECT_NEAR(out.weights[j], w[j], 1e-4) << j;
}

TEST(SolverTest, LostMarkersDropOutOfTheSolve) {
    const Face face;
    BlendshapeSolver solver(face.layout, SolverParams{}, face.profile);
    BlendshapeSolver fresh(face.layout, SolverParams{}, face.profile);
    std::vector<Vec2> p = face.positions({0.5, 0.5, 0.25, 0.75});
    p[1].y += 1.5F;  // noise, so which rows take part matters
    p[3].x -= 1.0F;
    const Output full = run(fresh, p, tracked(p));

    std::vector<MarkerObservation> obs = tracked(p);
    obs[4].lost = true;  // lipR
    const Output lost = run(solver, p, obs);
    std::vector<Vec2> corrupt = p;
    corrupt[4] = {1e6F, -1e6F};
    const Output corrupted = run(solver, corrupt, obs);
    EXPECT_EQ(corrupted.weights, lost.weights);
    EXPECT_EQ(corrupted.residuals, lost.residuals);
    EXPECT_NE(lost.weights, full.weights);

    // The reference: NNLS on the tracked rows, the ridge still from the whole basis.
    const Eigen::MatrixXd B = regionBasis(face.layout, face.profile, 1);
    const double lambda2 = 1e-3 * B.squaredNorm() / 3.0;
    const Eigen::MatrixXd Bt = B.topRows(4);  // chin, lipL
    Eigen::VectorXd o(4);
    o << p[1].x - face.profile.rest[1].x, p[1].y - face.profile.rest[1].y,
        p[3].x - face.profile.rest[3].x, p[3].y - face.profile.rest[3].y;
    const Eigen::VectorXd w = nnlsSolve(Bt, o, lambda2);
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(lost.weights[k + 1], std::min(w(k), 1.0), 1e-6) << k;
    EXPECT_NEAR(lost.residuals[1], (o - Bt * w).norm() / 2.0, 1e-6);
    EXPECT_EQ(lost.weights[0], full.weights[0]);  // the other region is untouched

    // Found again: back to the full solve.
    const Output regained = run(solver, p, tracked(p));
    for (int j = 0; j < 4; ++j) EXPECT_NEAR(regained.weights[j], full.weights[j], 1e-7) << j;
    EXPECT_NEAR(regained.residuals[1], full.residuals[1], 1e-7);
}

TEST(SolverTest, RegionsAreIndependent) {
    const Face face;
    BlendshapeSolver solver(face.layout, SolverParams{}, face.profile);
    std::vector<Vec2> p = face.positions({0.5, 0.25, 0.5, 0.75});
    const Output base = run(solver, p);
    p[0] = {0.0F, 0.0F};
    p[2] = {500.0F, 500.0F};
    const Output moved = run(solver, p);
    EXPECT_NE(moved.weights[0], base.weights[0]);
    EXPECT_NE(moved.residuals[0], base.residuals[0]);
    for (int j = 1; j < 4; ++j) EXPECT_EQ(moved.weights[j], base.weights[j]) << j;
    EXPECT_EQ(moved.residuals[1], base.residuals[1]);

    // A region with every marker lost solves to neutral with no residual; the other is
    // unaffected.
    std::vector<MarkerObservation> obs = tracked(p);
    obs[0].lost = obs[2].lost = true;
    const Output blind = run(solver, p, obs);
    EXPECT_EQ(blind.weights[0], 0.0F);
    EXPECT_EQ(blind.residuals[0], 0.0F);
    for (int j = 1; j < 4; ++j) EXPECT_EQ(blind.weights[j], base.weights[j]) << j;
}

// One region, jawLeft and jawRight captured as near mirror images: their sum is 0.1 px.
struct JawPair {
    Layout layout;
    Profile profile;
    std::vector<Vec2> left;

    JawPair() {
        layout.regions = {"lower"};
        for (const char* name : {"chin", "lipL", "lipR"}) {
            MarkerDef m;
            m.name = name;
            layout.markers.push_back(m);
        }
        layout.groups = {{"jawLeft", 0}, {"jawRight", 0}};
        layout.blendshapes = {{"jawLeft", 0, {1, 1, 1}}, {"jawRight", 1, {1, 1, 1}}};
        const std::vector<Vec2> rest = {{160, 200}, {130, 170}, {190, 170}};
        left = {{148, 201}, {124, 170}, {182, 170.5F}};
        const std::vector<Vec2> right = {{172, 199}, {136, 170}, {198, 169.6F}};
        profile = makeProfile(layout, rest, {left, right});
    }

    std::vector<float> solve(const SolverParams& params, const std::vector<Vec2>& p) const {
        BlendshapeSolver solver(layout, params, profile);
        std::vector<float> weights(2), residuals(1);
        solver.solve(p, {}, weights, residuals);
        return weights;
    }
};

TEST(SolverTest, OpposingPairWithDefaultRidgeGivesThePureShape) {
    const JawPair jaw;
    const std::vector<float> pure = jaw.solve(SolverParams{}, jaw.left);
    EXPECT_NEAR(pure[0], 1.0F, 2e-3F);
    EXPECT_LT(pure[1], 1e-3F);
    // 0.3 px of noise along the pair's small asymmetric part (their sum): plain NNLS on the
    // captured vectors would explain it with weights that cancel (jawLeft 1 + t, jawRight t,
    // t = 3; see NnlsTest.OpposingPairWithoutRidgeIsDegenerate). The solver makes opposing
    // pairs exact opposites first, so the sum buys no fit: even without the ridge jawRight
    // stays at zero, and with it jawLeft stays at 1.
    std::vector<Vec2> noisy = jaw.left;
    noisy[2].y += 0.3F;
    const std::vector<float> plain = jaw.solve(ridge(0.0), noisy);
    EXPECT_NEAR(plain[0], 1.0F, 0.1F);
    EXPECT_LT(plain[1], 0.1F);
    // Helmet shake while solving: a uniform shift is not turned into jawLeft + jawRight.
    std::vector<Vec2> shaken = jaw.left;
    for (Vec2& p : shaken) p = p + Vec2{0.0F, 0.4F};
    const std::vector<float> steady = jaw.solve(SolverParams{}, shaken);
    EXPECT_NEAR(steady[0], 1.0F, 0.05F);
    EXPECT_LT(steady[1], 0.05F);
    const std::vector<float> ridged = jaw.solve(SolverParams{}, noisy);
    EXPECT_NEAR(ridged[0], 1.0F, 0.1F);
    EXPECT_LT(ridged[1], 0.1F);
}

}  // namespace
}  // namespace facebox
