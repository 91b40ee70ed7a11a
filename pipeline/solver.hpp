// Blendshape solve (thesis 3.6.2, 4.5): per region, w = argmin ||O - B w||^2 + lambda^2 ||w||^2
// with w >= 0, where O is the smoothed marker positions minus the rest pose and B the region's
// calibrated basis. Regions are solved independently.
//
// The ridge term lambda^2 = regularization * trace(B^T B) / n keeps opposing pairs stable:
// with jawRight ~ -jawLeft, plain NNLS can add t to both weights for free; the ridge makes
// the smallest such t (zero) the unique optimum. That only holds for exact opposites: with
// jawLeft = v + e and jawRight = -v + e (e small: calibration noise, helmet shake while
// posing), the sum of the two weights buys motion along e for almost nothing and wanders
// (0.14 rms on jawLeft on synthetic footage with 0.3 px shake). So pairs the calibration
// report calls "opposing" (cosine < -0.95) are made exact opposites, +-(a - b) / 2, before
// anything else: the small asymmetric part e is given up (it is mostly noise), and the ridge
// then pins the pair's sum to zero (weight RMSE on the same footage: 0.016). Normal equations G = B^T B + lambda^2 I are
// precomputed per region; markers that are lost this frame drop out of the solve (their rows
// are removed and G recomputed, only when the set of lost markers changes).
// Output weights are clamped to [0, 1]; each region's residual ||O - B w|| / sqrt(rows) (RMS
// pixels, before clamping) is kept as a solve-quality figure.
//
// Allocation-free after construction.
#pragma once

#include <Eigen/Core>
#include <span>
#include <vector>

#include "pipeline/layout.hpp"
#include "pipeline/nnls.hpp"
#include "pipeline/profile.hpp"
#include "pipeline/tracker.hpp"

namespace facebox {

class BlendshapeSolver {
public:
    BlendshapeSolver(const Layout& layout, const SolverParams& params, const Profile& profile);

    // positions: smoothed marker positions (all markers); observations: for the lost flags.
    // weights: one per blendshape (layout order), clamped to [0, 1].
    // residuals: one per region (layout order), RMS pixels.
    void solve(std::span<const Vec2> positions, std::span<const MarkerObservation> observations,
               std::span<float> weights, std::span<float> residuals);

    // The calibrated model's position of every marker: each region solved with the markers
    // tracked in `observations` (raw positions), then rest + B w for all its markers, lost
    // ones included, moved by the mean of what the model leaves unexplained on the tracked
    // ones. A marker whose region has no tracked marker gets NaN. The tracker searches lost
    // markers there (tracker.hpp).
    void predict(std::span<const Vec2> positions, std::span<const MarkerObservation> observations,
                 std::span<Vec2> predicted);

    [[nodiscard]] std::size_t regionCount() const { return regions_.size(); }

private:
    // A Gram matrix for one lost set and the NNLS that solves on it. The solve and the
    // prediction have one each: their lost sets can differ (the prediction leaves out markers
    // it does not trust), and so can the blendshapes their raw and smoothed positions leave at
    // zero; shared, each would rebuild the matrix and restart from the other's passive set,
    // and factorise, every frame.
    struct Fit {
        Eigen::MatrixXd gram;         // n x n, B^T B + lambda^2 I over tracked rows
        std::vector<char> lost_mask;  // the lost set gram was built for
        Nnls nnls;
        explicit Fit(int n) : nnls(n) {}
    };
    struct Region {
        std::vector<int> markers;      // layout marker indices
        std::vector<int> blendshapes;  // layout blendshape indices
        Eigen::MatrixXd basis;         // 2m x n
        double lambda2 = 0.0;
        Eigen::VectorXd offset;        // 2m, O
        Eigen::VectorXd rhs;           // n, B^T O
        Eigen::VectorXd w;             // n
        Eigen::VectorXd fit;           // 2m, B w
        int rows = 0;                  // tracked rows in the last solve
        Fit solving;
        Fit predicting;
        explicit Region(int n) : solving(n), predicting(n) {}
    };
    void rebuildGram(const Region& r, Fit& f, std::span<const MarkerObservation> observations);
    // w and B w of one region by `f` (offset, rows and f's lost mask updated).
    void solveRegion(Region& r, Fit& f, std::span<const Vec2> positions,
                     std::span<const MarkerObservation> observations);

    std::vector<Vec2> rest_;
    std::vector<Region> regions_;
};

}  // namespace facebox
