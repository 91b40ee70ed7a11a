// Non-negative least squares, Lawson & Hanson (1974/1995, "Solving Least Squares Problems",
// ch. 23), written here because Eigen 3.4 has none (its unsupported NNLS module arrived
// later) and the thesis' third-party C code mutates its input and allocates per call.
//
// This form works on the normal equations: given G = B^T B + lambda^2 I and g = B^T o it
// minimises ||B w - o||^2 + lambda^2 ||w||^2 subject to w >= 0. G is precomputed once per
// calibration, so a frame costs one n-vector (B^T o) plus small Cholesky solves on the
// passive set. The passive set of the previous call is the warm start of the next: facial
// motion is smooth, so the set rarely changes between frames and one solve usually suffices.
//
// All storage is sized by the constructor's max_n; solve() allocates nothing.
#pragma once

#include <Eigen/Core>
#include <vector>

namespace facebox {

struct NnlsStats {
    int iterations = 0;      // outer (add-a-variable) iterations
    int solves = 0;          // Cholesky solves performed
    int rows_factored = 0;   // rows of the Cholesky factor computed (the others were kept)
    bool converged = true;   // false if the iteration cap was hit
};

class Nnls {
public:
    explicit Nnls(int max_n);

    // Solves for w (size n <= max_n). G must be symmetric positive definite on every subset
    // (a ridge term > 0 guarantees it). w's input is ignored; the passive set of the previous
    // solve (if any, and if warm starting) is where the search starts.
    NnlsStats solve(const Eigen::Ref<const Eigen::MatrixXd>& G,
                    const Eigen::Ref<const Eigen::VectorXd>& g, Eigen::Ref<Eigen::VectorXd> w,
                    bool warm_start = true);

    // Forget the warm start (e.g. after the basis changed).
    void reset();

private:
    bool solvePassive(const Eigen::Ref<const Eigen::MatrixXd>& G,
                      const Eigen::Ref<const Eigen::VectorXd>& g, int n, NnlsStats& stats);
    void warmStart(const Eigen::Ref<const Eigen::MatrixXd>& G,
                   const Eigen::Ref<const Eigen::VectorXd>& g, int n,
                   Eigen::Ref<Eigen::VectorXd> w, NnlsStats& stats);
    void mainLoop(const Eigen::Ref<const Eigen::MatrixXd>& G,
                  const Eigen::Ref<const Eigen::VectorXd>& g, int n,
                  Eigen::Ref<Eigen::VectorXd> w, NnlsStats& stats);
    bool innerLoop(const Eigen::Ref<const Eigen::MatrixXd>& G,
                   const Eigen::Ref<const Eigen::VectorXd>& g, int n, int t,
                   Eigen::Ref<Eigen::VectorXd> w, NnlsStats& stats);

    int max_n_;
    int last_n_ = -1;               // n of the previous solve (the warm start's size)
    std::vector<char> passive_;     // 1 passive (free), 0 active (at zero), 2 rejected (nnls.cpp)
    std::vector<int> index_;        // passive indices, compacted
    Eigen::MatrixXd chol_;          // max_n x max_n: the Cholesky factor L (lower triangle)
    Eigen::MatrixXd chol_t_;        // ... and its transpose (L's rows as contiguous columns)
    Eigen::VectorXd inv_diag_;      // 1 / L(r, r)
    // The factor in chol_ is of G_PP for the passive variables fact_index_[0 .. fact_k_), in
    // that order, whose entries of G (lower triangle, in that order) are fact_g_: the next
    // solve keeps its leading rows that still apply (nnls.cpp, solvePassive).
    Eigen::MatrixXd fact_g_;
    std::vector<int> fact_index_;
    int fact_k_ = 0;
    std::vector<char> placed_;      // scratch: variables already in this solve's order
    Eigen::VectorXd z_;             // solution on the passive set (full length, 0 elsewhere)
    Eigen::VectorXd rhs_;           // scratch
    Eigen::VectorXd grad_;          // g - G w
};

// Convenience for tests and offline tools (allocates): argmin ||A w - b||^2 + ridge ||w||^2,
// w >= 0.
Eigen::VectorXd nnlsSolve(const Eigen::MatrixXd& A, const Eigen::VectorXd& b, double ridge = 0.0);

}  // namespace facebox
