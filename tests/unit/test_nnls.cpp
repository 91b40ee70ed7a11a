// Lawson-Hanson NNLS against brute force, degenerate bases, warm starts and opposing pairs.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <limits>
#include <random>

#include "pipeline/nnls.hpp"

namespace facebox {
namespace {

double objective(const Eigen::MatrixXd& A, const Eigen::VectorXd& b, double ridge,
                 const Eigen::VectorXd& w) {
    return (A * w - b).squaredNorm() + ridge * w.squaredNorm();
}

// The exact NNLS optimum by enumeration: the optimum is the unconstrained optimum on its own
// support, so the best feasible one over all 2^n supports is it. Supports whose normal
// matrix is singular are skipped (a smaller support reaches the same objective).
Eigen::VectorXd bruteForce(const Eigen::MatrixXd& A, const Eigen::VectorXd& b, double ridge) {
    const int n = static_cast<int>(A.cols());
    Eigen::VectorXd best = Eigen::VectorXd::Zero(n);
    double best_f = objective(A, b, ridge, best);
    for (unsigned mask = 1; mask < (1U << n); ++mask) {
        std::vector<int> s;
        for (int i = 0; i < n; ++i) {
            if (mask & (1U << i)) s.push_back(i);
        }
        const auto k = static_cast<Eigen::Index>(s.size());
        Eigen::MatrixXd As(A.rows(), k);
        for (Eigen::Index j = 0; j < k; ++j) As.col(j) = A.col(s[j]);
        Eigen::MatrixXd G = As.transpose() * As;
        G.diagonal().array() += ridge;
        const Eigen::FullPivLU<Eigen::MatrixXd> lu(G);
        if (!lu.isInvertible()) continue;
        const Eigen::VectorXd ws = lu.solve(As.transpose() * b);
        if ((ws.array() < 0.0).any()) continue;
        Eigen::VectorXd w = Eigen::VectorXd::Zero(n);
        for (Eigen::Index j = 0; j < k; ++j) w(s[j]) = ws(j);
        const double f = objective(A, b, ridge, w);
        if (f < best_f) {
            best_f = f;
            best = w;
        }
    }
    return best;
}

Eigen::MatrixXd randomMatrix(std::mt19937& rng, int rows, int cols) {
    std::normal_distribution<double> d(0.0, 1.0);
    Eigen::MatrixXd m(rows, cols);
    for (int c = 0; c < cols; ++c) {
        for (int r = 0; r < rows; ++r) m(r, c) = d(rng);
    }
    return m;
}

// A^T A with a small ridge (1e-3 of the mean squared column norm), positive definite.
Eigen::MatrixXd ridgedGram(const Eigen::MatrixXd& A) {
    Eigen::MatrixXd G = A.transpose() * A;
    G.diagonal().array() += 1e-3 * A.squaredNorm() / static_cast<double>(A.cols());
    return G;
}

// A fixed random basis and targets that move slowly through the span of three directions and
// beyond it, so variables keep entering and leaving the passive set: g(t) = A^T b(t).
struct MovingTargets {
    Eigen::MatrixXd A, dirs, G;
    double f1, f2;
    MovingTargets(unsigned seed, int rows, int n, double f1_, double f2_) : f1(f1_), f2(f2_) {
        std::mt19937 rng(seed);
        A = randomMatrix(rng, rows, n);
        dirs = randomMatrix(rng, rows, 3);
        G = ridgedGram(A);
    }
    [[nodiscard]] Eigen::VectorXd g(double t) const {
        const Eigen::VectorXd b = std::cos(t) * dirs.col(0) + std::sin(f1 * t) * dirs.col(1) +
                                  std::sin(f2 * t) * dirs.col(2);
        return A.transpose() * b;
    }
};

// Karush-Kuhn-Tucker conditions of min 1/2 w^T G w - g^T w, w >= 0.
void expectKkt(const Eigen::MatrixXd& G, const Eigen::VectorXd& g, const Eigen::VectorXd& w) {
    const Eigen::VectorXd grad = g - G * w;
    for (Eigen::Index i = 0; i < w.size(); ++i) {
        EXPECT_GE(w(i), 0.0);
        if (w(i) > 0.0) {
            EXPECT_NEAR(grad(i), 0.0, 1e-9) << "free variable " << i;
        } else {
            EXPECT_LE(grad(i), 1e-9) << "bound variable " << i;
        }
    }
}

void compareWithBruteForce(double ridge, int rows_extra, unsigned seed) {
    std::mt19937 rng(seed);
    int active_seen = 0;
    for (int trial = 0; trial < 300; ++trial) {
        const int n = 1 + trial % 6;
        const int rows = std::max(1, n + rows_extra);
        const Eigen::MatrixXd A = randomMatrix(rng, rows, n);
        const Eigen::VectorXd b = randomMatrix(rng, rows, 1);
        const Eigen::VectorXd expected = bruteForce(A, b, ridge);
        const Eigen::VectorXd w = nnlsSolve(A, b, ridge);
        ASSERT_EQ(w.size(), n);
        for (int i = 0; i < n; ++i) {
            EXPECT_NEAR(w(i), expected(i), 1e-8) << "trial " << trial << " var " << i;
        }
        active_seen += (expected.array() == 0.0).any() ? 1 : 0;
    }
    EXPECT_GT(active_seen, 100);  // the constraints were actually exercised
}

TEST(NnlsTest, MatchesBruteForceWithoutRidge) {
    compareWithBruteForce(0.0, 3, 1);
}

TEST(NnlsTest, MatchesBruteForceWithRidge) {
    compareWithBruteForce(0.1, 3, 2);
}

TEST(NnlsTest, MatchesBruteForceUnderdeterminedWithRidge) {
    // Fewer rows than columns: only the ridge makes the optimum unique.
    compareWithBruteForce(0.05, -3, 3);
}

TEST(NnlsTest, KktHoldsOnLargerProblems) {
    std::mt19937 rng(4);
    Nnls nnls(24);
    for (int trial = 0; trial < 50; ++trial) {
        const Eigen::MatrixXd A = randomMatrix(rng, 40, 24);
        const Eigen::VectorXd b = randomMatrix(rng, 40, 1);
        Eigen::MatrixXd G = A.transpose() * A;
        G.diagonal().array() += 1e-3;
        const Eigen::VectorXd g = A.transpose() * b;
        Eigen::VectorXd w(24);
        const NnlsStats stats = nnls.solve(G, g, w);
        EXPECT_TRUE(stats.converged);
        EXPECT_LE(stats.iterations, 3 * 24);
        expectKkt(G, g, w);
    }
}

TEST(NnlsTest, DuplicateColumnsWithoutRidgeReachTheMinimum) {
    // w is not unique (any split between the twins fits equally), the fit and objective are.
    std::mt19937 rng(5);
    for (int trial = 0; trial < 50; ++trial) {
        Eigen::MatrixXd A = randomMatrix(rng, 8, 4);
        A.col(3) = A.col(1);
        const Eigen::VectorXd b = randomMatrix(rng, 8, 1);
        const Eigen::VectorXd expected = bruteForce(A, b, 0.0);
        const Eigen::VectorXd w = nnlsSolve(A, b, 0.0);
        EXPECT_TRUE((w.array() >= 0.0).all());
        EXPECT_NEAR(objective(A, b, 0.0, w), objective(A, b, 0.0, expected), 1e-9);
        EXPECT_LT((A * w - A * expected).norm(), 1e-8);
        EXPECT_NEAR(w(1) + w(3), expected(1) + expected(3), 1e-8);
    }
}

TEST(NnlsTest, DuplicateColumnsWithRidgeSplitEvenly) {
    std::mt19937 rng(6);
    for (int trial = 0; trial < 50; ++trial) {
        Eigen::MatrixXd A = randomMatrix(rng, 8, 4);
        A.col(2) = A.col(0);
        const Eigen::VectorXd b = randomMatrix(rng, 8, 1);
        const Eigen::VectorXd expected = bruteForce(A, b, 0.01);
        const Eigen::VectorXd w = nnlsSolve(A, b, 0.01);
        EXPECT_NEAR(w(0), w(2), 1e-9);
        for (int i = 0; i < 4; ++i) EXPECT_NEAR(w(i), expected(i), 1e-8);
    }
}

TEST(NnlsTest, ZeroColumnGetsZeroWeight) {
    std::mt19937 rng(7);
    for (double ridge : {0.0, 0.01}) {
        for (int trial = 0; trial < 30; ++trial) {
            Eigen::MatrixXd A = randomMatrix(rng, 8, 4);
            A.col(1).setZero();
            const Eigen::VectorXd b = randomMatrix(rng, 8, 1);
            const Eigen::VectorXd w = nnlsSolve(A, b, ridge);
            EXPECT_EQ(w(1), 0.0);
            const Eigen::VectorXd expected = bruteForce(A, b, ridge);
            for (int i = 0; i < 4; ++i) EXPECT_NEAR(w(i), expected(i), 1e-8);
        }
    }
}

TEST(NnlsTest, RankDeficientWithRidgeMatchesBruteForce) {
    std::mt19937 rng(8);
    for (int trial = 0; trial < 50; ++trial) {
        Eigen::MatrixXd A = randomMatrix(rng, 10, 5);
        A.col(4) = 0.5 * A.col(0) + A.col(2);  // rank 4
        const Eigen::VectorXd b = randomMatrix(rng, 10, 1);
        const Eigen::VectorXd expected = bruteForce(A, b, 1e-3);
        const Eigen::VectorXd w = nnlsSolve(A, b, 1e-3);
        for (int i = 0; i < 5; ++i) EXPECT_NEAR(w(i), expected(i), 1e-8);
    }
}

TEST(NnlsTest, TrivialCases) {
    const Eigen::MatrixXd A = Eigen::MatrixXd::Identity(3, 3);
    EXPECT_EQ(nnlsSolve(A, Eigen::VectorXd::Zero(3)), Eigen::VectorXd::Zero(3));
    EXPECT_EQ(nnlsSolve(A, Eigen::Vector3d(-1, -2, -3)), Eigen::VectorXd::Zero(3));
    const Eigen::VectorXd w = nnlsSolve(A, Eigen::Vector3d(1, -2, 3));
    EXPECT_NEAR(w(0), 1.0, 1e-15);
    EXPECT_EQ(w(1), 0.0);
    EXPECT_NEAR(w(2), 3.0, 1e-15);
    // n = 0 is a valid, empty problem.
    Nnls empty(0);
    Eigen::VectorXd none(0);
    EXPECT_TRUE(empty.solve(Eigen::MatrixXd(0, 0), Eigen::VectorXd(0), none).converged);
}

TEST(NnlsTest, StatsCountIterationsAndSolves) {
    // Diagonal G, all variables positive: cold start adds them one at a time.
    const Eigen::MatrixXd G = Eigen::Vector4d(1, 2, 3, 4).asDiagonal();
    const Eigen::Vector4d g(4, 3, 2, 1);
    Nnls nnls(4);
    Eigen::VectorXd w(4);
    NnlsStats cold = nnls.solve(G, g, w, false);
    EXPECT_EQ(cold.iterations, 4);
    EXPECT_EQ(cold.solves, 4);
    EXPECT_TRUE(cold.converged);
    // Warm: the previous passive set is already optimal, one solve and no iteration.
    NnlsStats warm = nnls.solve(G, g, w, true);
    EXPECT_EQ(warm.iterations, 0);
    EXPECT_EQ(warm.solves, 1);
    for (int i = 0; i < 4; ++i) EXPECT_NEAR(w(i), g(i) / G(i, i), 1e-15);
    nnls.reset();
    EXPECT_EQ(nnls.solve(G, g, w, true).solves, 4);
}

TEST(NnlsTest, WarmStartMatchesColdStartOnSlowlyVaryingProblems) {
    const int n = 6;
    const MovingTargets targets(9, 12, n, 1.7, 0.3);
    const Eigen::MatrixXd& G = targets.G;
    Nnls warm(n);
    Nnls cold(n);
    Eigen::VectorXd ww(n), wc(n), previous = Eigen::VectorXd::Zero(n);
    int warm_solves = 0, cold_solves = 0, set_changes = 0;
    for (int frame = 0; frame < 600; ++frame) {
        const Eigen::VectorXd g = targets.g(0.01 * frame);
        warm_solves += warm.solve(G, g, ww, true).solves;
        cold_solves += cold.solve(G, g, wc, false).solves;
        for (int i = 0; i < n; ++i) {
            ASSERT_NEAR(ww(i), wc(i), 1e-10) << "frame " << frame;
            set_changes += (ww(i) > 0.0) != (previous(i) > 0.0) ? 1 : 0;
        }
        previous = ww;
        expectKkt(G, g, ww);
    }
    EXPECT_GT(set_changes, 10);
    EXPECT_LT(warm_solves, cold_solves / 2);
}

// The Cholesky factor is kept from solve to solve: a solve on the last one's passive set and
// entries of G computes no row of it, one that adds a variable computes that row alone, and
// whatever was kept, the answer is the one a fresh solver gives for the same order (to the bit)
// and the optimum (to round-off). G changed in place is factorised again.
TEST(NnlsTest, TheFactorIsKeptAndGrownNotRedone) {
    std::mt19937 rng(4);
    const int n = 7;
    const Eigen::MatrixXd A = randomMatrix(rng, 14, n);
    Eigen::MatrixXd G = ridgedGram(A);
    // A diagonal-dominant variant whose optimum has every variable positive.
    const Eigen::VectorXd g = G * Eigen::VectorXd::LinSpaced(n, 1.0, 2.0);
    Nnls nnls(n);
    Eigen::VectorXd w(n), again(n);
    const NnlsStats first = nnls.solve(G, g, w, false);
    EXPECT_EQ(first.iterations, n) << "every variable is positive at the optimum";
    EXPECT_EQ(first.rows_factored, n) << "cold: one row appended per variable added, none redone";
    for (int i = 0; i < n; ++i) EXPECT_NEAR(w(i), 1.0 + i / (n - 1.0), 1e-9);
    const NnlsStats second = nnls.solve(G, g, again);
    EXPECT_EQ(second.solves, 1);
    EXPECT_EQ(second.rows_factored, 0) << "same passive set, same G";
    EXPECT_EQ(again, w);
    // The same entries of G in another buffer count as the same.
    const Eigen::MatrixXd copy = G;
    EXPECT_EQ(nnls.solve(copy, g, again).rows_factored, 0);
    // An entry of G changed in place: the rows from the first one that uses it are redone (where
    // that row is depends on the order the variables joined in), and the answer is the new
    // optimum.
    G(n - 2, n - 2) *= 1.5;
    const NnlsStats changed = nnls.solve(G, g, again);
    EXPECT_GE(changed.rows_factored, 1);
    expectKkt(G, g, again);
    Nnls fresh(n);
    Eigen::VectorXd cold(n);
    fresh.solve(G, g, cold, false);
    for (int i = 0; i < n; ++i) EXPECT_NEAR(again(i), cold(i), 1e-12) << i;
    // reset() forgets it.
    nnls.reset();
    EXPECT_EQ(nnls.solve(G, g, again).rows_factored, n);
}

// A variable leaving the passive set and another joining (targets moving through the span):
// the kept-and-grown factor gives the optimum on every frame, as a solver that starts cold each
// time does, while computing far fewer rows.
TEST(NnlsTest, AGrownFactorFollowsAChangingPassiveSet) {
    const int n = 9;
    const MovingTargets targets(21, 18, n, 1.3, 0.4);
    const Eigen::MatrixXd& G = targets.G;
    Nnls warm(n);
    Eigen::VectorXd ww(n), wc(n);
    int rows = 0, cold_rows = 0;
    for (int frame = 0; frame < 300; ++frame) {
        const Eigen::VectorXd g = targets.g(0.02 * frame);
        rows += warm.solve(G, g, ww, true).rows_factored;
        Nnls cold(n);
        cold_rows += cold.solve(G, g, wc, false).rows_factored;
        for (int i = 0; i < n; ++i) ASSERT_NEAR(ww(i), wc(i), 1e-10) << "frame " << frame;
        expectKkt(G, g, ww);
    }
    EXPECT_LT(rows, cold_rows / 4);
}

TEST(NnlsTest, WarmStartSurvivesAChangeOfSize) {
    Nnls nnls(5);
    Eigen::VectorXd w5(5), w3(3);
    nnls.solve(Eigen::MatrixXd::Identity(5, 5), Eigen::VectorXd::Ones(5), w5);
    nnls.solve(Eigen::MatrixXd::Identity(3, 3), Eigen::Vector3d(1, -1, 2), w3);
    EXPECT_EQ(w3, Eigen::Vector3d(1, 0, 2));
}

// jawLeft moves the chin marker left, jawRight right: the columns are near negatives.
struct OpposingPair {
    Eigen::MatrixXd B{8, 2};
    Eigen::VectorXd left{8};
    OpposingPair() {
        left << -12, 1, -10, 0, -6, 0.5, -3, 0;
        B.col(0) = left;
        B.col(1) = -left;
        B(1, 1) += 0.1;  // the actor's jawRight is not quite a mirror of jawLeft
    }
    // lambda^2 the solver uses with SolverParams' default regularization (1e-3).
    [[nodiscard]] double defaultRidge() const { return 1e-3 * B.squaredNorm() / 2.0; }
};

TEST(NnlsTest, OpposingPairWithDefaultRidgeGivesThePureShape) {
    const OpposingPair p;
    const Eigen::VectorXd w = nnlsSolve(p.B, p.left, p.defaultRidge());
    EXPECT_NEAR(w(0), 1.0, 2e-3);  // ridge shrinkage: 1 / (1 + 1e-3)
    EXPECT_NEAR(w(1), 0.0, 1e-3);
    // The same with tracking noise along the tiny difference direction.
    Eigen::VectorXd noisy = p.left;
    noisy(1) += 0.3;
    const Eigen::VectorXd wn = nnlsSolve(p.B, noisy, p.defaultRidge());
    EXPECT_NEAR(wn(0), 1.0, 0.02);
    EXPECT_LT(wn(1), 0.02);
}

TEST(NnlsTest, OpposingPairWithoutRidgeIsDegenerate) {
    // With exact negatives, w = (1 + t, t) fits a pure jawLeft perfectly for every t >= 0:
    // the solution set is a ray, and which point NNLS returns is an accident of its path.
    Eigen::MatrixXd exact(8, 2);
    const OpposingPair p;
    exact.col(0) = p.left;
    exact.col(1) = -p.left;
    for (double t : {0.0, 0.5, 3.0, 100.0}) {
        EXPECT_NEAR(objective(exact, p.left, 0.0, Eigen::Vector2d(1 + t, t)), 0.0, 1e-9);
    }
    const Eigen::VectorXd w = nnlsSolve(exact, p.left, 0.0);
    EXPECT_NEAR(w(0) - w(1), 1.0, 1e-9);
    // Real poses are only near negatives, which makes the optimum unique but unstable: 0.3 px
    // of noise along their 0.1 px difference becomes large weights that cancel.
    Eigen::VectorXd noisy = p.left;
    noisy(1) += 0.3;
    const Eigen::VectorXd wn = nnlsSolve(p.B, noisy, 0.0);
    EXPECT_GT(wn(1), 2.0);
    EXPECT_NEAR(wn(0) - wn(1), 1.0, 0.05);
}

}  // namespace
}  // namespace facebox
