// Lawson-Hanson NNLS on the normal equations, with a warm-started passive set (see nnls.hpp).
#include "pipeline/nnls.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>

namespace facebox {
namespace {

// passive_ states. Rejected: the variable's gradient said "add me" but its solve said
// otherwise (round-off at the optimum); it is skipped until the passive set next grows.
constexpr char kActive = 0;
constexpr char kPassive = 1;
constexpr char kRejected = 2;

// A Cholesky pivot this small relative to its diagonal entry means the passive columns are
// linearly dependent (only possible without a ridge term).
constexpr double kPivotTolerance = 1e-12;
// Gradient entries below this (relative to the problem's scale) count as zero.
constexpr double kGradientTolerance = 1e-12;

}  // namespace

Nnls::Nnls(int max_n)
    : max_n_(std::max(max_n, 0)),
      passive_(static_cast<std::size_t>(max_n_), kActive),
      index_(static_cast<std::size_t>(max_n_), 0),
      chol_(max_n_, max_n_),
      chol_t_(max_n_, max_n_),
      inv_diag_(max_n_),
      fact_g_(max_n_, max_n_),
      fact_index_(static_cast<std::size_t>(max_n_), -1),
      placed_(static_cast<std::size_t>(max_n_), 0),
      z_(max_n_),
      rhs_(max_n_),
      grad_(max_n_) {}

void Nnls::reset() {
    std::fill(passive_.begin(), passive_.end(), kActive);
    last_n_ = -1;
    fact_k_ = 0;
}

// Solves G_PP z_P = g_P by Cholesky into z_ (zero outside P). False if G_PP is not
// numerically positive definite.
//
// The factor is kept from solve to solve and grown, not redone: the passive set changes by a
// variable or two at a time (the warm start drops some, the main loop adds one), and the
// leading rows of a Cholesky factor depend only on the leading block of the matrix. So the
// order of P is the last factor's order with the variables that left taken out, then the
// variables that joined; the rows before the first one that left are kept if their entries of
// G are unchanged (compared exactly), and each further row r is appended: its entries
// L(r, c) = (G(r, c) - L(r, 0) L(c, 0) - ... - L(r, c-1) L(c, c-1)) / L(c, c), by a forward
// substitution down the contiguous columns of L (dividing by L(c, c) as a product with its
// reciprocal), and L(r, r) = sqrt(G(r, r) - sum L(r, c)^2). Every entry sees the same operations
// in the same order as a full factorisation of G_PP in that order would, so the factor is the
// same to the bit whichever rows were kept. Appending a variable costs O(k^2), where
// factorising anew costs O(k^3) with a divide and a square root chained on every column.
bool Nnls::solvePassive(const Eigen::Ref<const Eigen::MatrixXd>& G,
                        const Eigen::Ref<const Eigen::VectorXd>& g, int n, NnlsStats& stats) {
    // This solve's order: the factor's variables that are still passive, then the others.
    int k = 0;
    int keep = 0;  // rows of the factor that are still its leading rows
    for (int i = 0; i < n; ++i) placed_[i] = 0;
    for (int c = 0; c < fact_k_; ++c) {
        const int i = fact_index_[c];
        if (i >= n || passive_[i] != kPassive) continue;
        if (keep == k && k == c) keep = k + 1;
        index_[k++] = i;
        placed_[i] = 1;
    }
    for (int i = 0; i < n; ++i) {
        z_[i] = 0.0;
        if (passive_[i] == kPassive && placed_[i] == 0) index_[k++] = i;
    }
    // Kept rows must have been factorised from the same entries of G.
    for (int r = 0; r < keep; ++r) {
        const int ir = index_[r];
        for (int c = 0; c <= r; ++c) {
            if (fact_g_(r, c) != G(ir, index_[c])) {
                keep = r;
                break;
            }
        }
    }
    for (int r = keep; r < k; ++r) {  // append row r
        const int ir = index_[r];
        double* const x = rhs_.data();
        for (int c = 0; c < r; ++c) {
            x[c] = G(ir, index_[c]);
            fact_g_(r, c) = x[c];
        }
        fact_g_(r, r) = G(ir, ir);
        double pivot = G(ir, ir);
        for (int p = 0; p < r; ++p) {  // L(0..r-1, 0..r-1) x = G(r, 0..r-1), column by column
            const double* const col = &chol_(0, p);
            x[p] = x[p] * inv_diag_[p];
            for (int c = p + 1; c < r; ++c) x[c] -= col[c] * x[p];
            pivot -= x[p] * x[p];
        }
        if (!(pivot > kPivotTolerance * std::abs(G(ir, ir)))) {
            std::copy(index_.begin(), index_.begin() + r, fact_index_.begin());
            fact_k_ = r;  // the rows before r are a factor of their block
            return false;
        }
        double* const row = &chol_t_(0, r);  // row r of L, contiguous, for L^T z = y
        for (int c = 0; c < r; ++c) chol_(r, c) = row[c] = x[c];
        chol_(r, r) = row[r] = std::sqrt(pivot);
        inv_diag_[r] = 1.0 / chol_(r, r);
        ++stats.rows_factored;
    }
    std::copy(index_.begin(), index_.begin() + k, fact_index_.begin());
    fact_k_ = k;
    // Both substitutions column by column (each step a contiguous update of the entries still
    // to come, which vectorises), by the diagonal's reciprocals (no divide in the chain).
    for (int r = 0; r < k; ++r) rhs_[r] = g[index_[r]];
    for (int p = 0; p < k; ++p) {  // L y = g_P
        const double* const col = &chol_(0, p);
        const double y = rhs_[p] * inv_diag_[p];
        rhs_[p] = y;
        for (int r = p + 1; r < k; ++r) rhs_[r] -= col[r] * y;
    }
    for (int r = k - 1; r >= 0; --r) {  // L^T z = y, by the rows of L
        const double* const row = &chol_t_(0, r);
        const double zr = rhs_[r] * inv_diag_[r];
        rhs_[r] = zr;
        for (int p = 0; p < r; ++p) rhs_[p] -= row[p] * zr;
        z_[index_[r]] = zr;
    }
    return true;
}

NnlsStats Nnls::solve(const Eigen::Ref<const Eigen::MatrixXd>& G,
                      const Eigen::Ref<const Eigen::VectorXd>& g, Eigen::Ref<Eigen::VectorXd> w,
                      bool warm_start) {
    NnlsStats stats;
    const int n = static_cast<int>(g.size());
    assert(n <= max_n_ && G.rows() == n && G.cols() == n && w.size() == n);
    if (n > max_n_ || G.rows() != n || G.cols() != n || w.size() != n) {
        w.setZero();
        stats.converged = false;
        return stats;
    }
    if (!warm_start || n != last_n_) std::fill(passive_.begin(), passive_.end(), kActive);
    last_n_ = n;
    for (int i = 0; i < n; ++i) {
        if (passive_[i] == kRejected) passive_[i] = kActive;
        w[i] = 0.0;
    }
    warmStart(G, g, n, w, stats);
    mainLoop(G, g, n, w, stats);
    return stats;
}

// From the previous passive set to a feasible point: solve on it and drop every variable whose
// solution is not positive until none is. Starts cold if the set does not factorise.
void Nnls::warmStart(const Eigen::Ref<const Eigen::MatrixXd>& G,
                     const Eigen::Ref<const Eigen::VectorXd>& g, int n,
                     Eigen::Ref<Eigen::VectorXd> w, NnlsStats& stats) {
    for (;;) {
        if (std::find(passive_.begin(), passive_.begin() + n, kPassive) == passive_.begin() + n) {
            return;
        }
        ++stats.solves;
        if (!solvePassive(G, g, n, stats)) {
            std::fill(passive_.begin(), passive_.begin() + n, kActive);
            return;
        }
        bool feasible = true;
        for (int i = 0; i < n; ++i) {
            if (passive_[i] == kPassive && z_[i] <= 0.0) {
                passive_[i] = kActive;
                feasible = false;
            }
        }
        if (feasible) break;
    }
    for (int i = 0; i < n; ++i) w[i] = z_[i];
}

void Nnls::mainLoop(const Eigen::Ref<const Eigen::MatrixXd>& G,
                    const Eigen::Ref<const Eigen::VectorXd>& g, int n,
                    Eigen::Ref<Eigen::VectorXd> w, NnlsStats& stats) {
    double scale = 0.0;
    for (int i = 0; i < n; ++i) scale = std::max({scale, std::abs(g[i]), std::abs(G(i, i))});
    const double tolerance = kGradientTolerance * scale;
    const int max_iterations = 3 * n;
    for (;;) {
        // grad = g - G w; w is zero outside the passive set. Column by column (G is
        // column-major): each entry sees the same subtractions in the same order as a row-wise
        // dot product would, but the loop is contiguous and vectorises.
        grad_.head(n) = g;
        for (int j = 0; j < n; ++j) {
            if (passive_[j] != kPassive) continue;
            const double* const col = G.col(j).data();
            const double wj = w[j];
            for (int i = 0; i < n; ++i) grad_[i] -= col[i] * wj;
        }
        int t = -1;
        for (int i = 0; i < n; ++i) {
            const double s = grad_[i];
            if (passive_[i] == kActive && s > tolerance && (t < 0 || s > grad_[t])) t = i;
        }
        if (t < 0) return;
        if (stats.iterations >= max_iterations) {
            stats.converged = false;
            return;
        }
        ++stats.iterations;
        passive_[t] = kPassive;
        if (!innerLoop(G, g, n, t, w, stats)) passive_[t] = kRejected;
    }
}

// Lawson-Hanson's inner loop after variable t joined the passive set: step from w towards the
// passive solution z as far as feasibility allows, drop the variables that hit zero, repeat
// until z is feasible. False (and w unchanged) if t cannot join: its column is dependent on
// the passive ones, or round-off made its gradient look positive.
bool Nnls::innerLoop(const Eigen::Ref<const Eigen::MatrixXd>& G,
                     const Eigen::Ref<const Eigen::VectorXd>& g, int n, int t,
                     Eigen::Ref<Eigen::VectorXd> w, NnlsStats& stats) {
    ++stats.solves;
    if (!solvePassive(G, g, n, stats) || z_[t] <= 0.0) return false;
    for (int i = 0; i < n; ++i) {
        if (passive_[i] == kRejected) passive_[i] = kActive;
    }
    for (;;) {
        int blocking = -1;
        double step = 1.0;
        for (int i = 0; i < n; ++i) {
            if (passive_[i] != kPassive || z_[i] > 0.0) continue;
            const double denom = w[i] - z_[i];
            const double a = denom > 0.0 ? w[i] / denom : 0.0;
            if (blocking < 0 || a < step) {
                step = a;
                blocking = i;
            }
        }
        if (blocking < 0) break;
        for (int i = 0; i < n; ++i) {
            if (passive_[i] != kPassive) continue;
            w[i] += step * (z_[i] - w[i]);
            if (i == blocking || w[i] <= 0.0) {
                w[i] = 0.0;
                passive_[i] = kActive;
            }
        }
        ++stats.solves;
        // A subset of a factorisable set has pivots at least as large, so this cannot fail
        // short of round-off; w is feasible, let the main loop carry on from it.
        if (!solvePassive(G, g, n, stats)) {
            stats.converged = false;
            return true;
        }
    }
    for (int i = 0; i < n; ++i) w[i] = passive_[i] == kPassive ? z_[i] : 0.0;
    return true;
}

Eigen::VectorXd nnlsSolve(const Eigen::MatrixXd& A, const Eigen::VectorXd& b, double ridge) {
    const Eigen::Index n = A.cols();
    Eigen::MatrixXd G = A.transpose() * A;
    G.diagonal().array() += ridge;
    const Eigen::VectorXd g = A.transpose() * b;
    Eigen::VectorXd w(n);
    Nnls nnls(static_cast<int>(n));
    nnls.solve(G, g, w, false);
    return w;
}

}  // namespace facebox
