// Per-region ridge-regularised NNLS blendshape solve (see solver.hpp).
#include "pipeline/solver.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>

#include "pipeline/calibration.hpp"

namespace facebox {
namespace {

// Without observations (offline tools, tests) every marker counts as tracked.
bool isLost(std::span<const MarkerObservation> observations, int marker) {
    return static_cast<std::size_t>(marker) < observations.size() && observations[marker].lost;
}

// Columns whose cosine is below -kPairCosineThreshold ("opposing" in the calibration report,
// e.g. jawLeft / jawRight) become exact opposites +-(a - b) / 2 (see solver.hpp).
void symmetriseOpposingPairs(Eigen::MatrixXd& basis) {
    const Eigen::Index n = basis.cols();
    std::vector<char> done(static_cast<std::size_t>(n), 0);
    for (Eigen::Index a = 0; a < n; ++a) {
        for (Eigen::Index b = a + 1; b < n; ++b) {
            if (done[a] || done[b]) continue;
            const double norm = basis.col(a).norm() * basis.col(b).norm();
            if (norm <= 0.0 || basis.col(a).dot(basis.col(b)) / norm >= -kPairCosineThreshold) {
                continue;
            }
            const Eigen::VectorXd d = 0.5 * (basis.col(a) - basis.col(b));
            basis.col(a) = d;
            basis.col(b) = -d;
            done[a] = done[b] = 1;
        }
    }
}

}  // namespace

BlendshapeSolver::BlendshapeSolver(const Layout& layout, const SolverParams& params,
                                   const Profile& profile)
    : rest_(profile.rest) {
    regions_.reserve(layout.regions.size());
    for (std::size_t index = 0; index < layout.regions.size(); ++index) {
        const int region = static_cast<int>(index);
        std::vector<int> shapes = layout.regionBlendshapes(region);
        Region& r = regions_.emplace_back(static_cast<int>(shapes.size()));
        r.markers = layout.regionMarkers(region);
        r.blendshapes = std::move(shapes);
        r.basis = regionBasis(layout, profile, region);  // throws if the profile does not fit
        symmetriseOpposingPairs(r.basis);
        const auto rows = r.basis.rows();
        const auto n = r.basis.cols();
        const double trace = r.basis.squaredNorm();  // trace(B^T B)
        r.lambda2 = n > 0 && trace > 0.0 ? std::max(params.regularization, 0.0) * trace / n : 0.0;
        for (Fit* f : {&r.solving, &r.predicting}) {
            f->gram = r.basis.transpose() * r.basis;
            f->gram.diagonal().array() += r.lambda2;
            f->lost_mask.assign(r.markers.size(), 0);
        }
        r.offset = Eigen::VectorXd::Zero(rows);
        r.rhs = Eigen::VectorXd::Zero(n);
        r.w = Eigen::VectorXd::Zero(n);
        r.fit = Eigen::VectorXd::Zero(rows);
    }
}

void BlendshapeSolver::rebuildGram(const Region& r, Fit& f,
                                   std::span<const MarkerObservation> observations) {
    for (std::size_t i = 0; i < r.markers.size(); ++i) {
        f.lost_mask[i] = isLost(observations, r.markers[i]) ? 1 : 0;
    }
    // gram(b, a) for b >= a, accumulated marker by marker into column a: each entry gets the
    // same terms in the same order as a dot product per entry would, but the entries of a
    // column are independent, so the work is not one long chain of dependent additions.
    const Eigen::Index n = r.basis.cols();
    for (Eigen::Index a = 0; a < n; ++a) {
        double* const col = f.gram.col(a).data();
        for (Eigen::Index b = a; b < n; ++b) col[b] = a == b ? r.lambda2 : 0.0;
        for (std::size_t i = 0; i < r.markers.size(); ++i) {
            if (f.lost_mask[i]) continue;
            const auto row = static_cast<Eigen::Index>(2 * i);
            const double xa = r.basis(row, a);
            const double ya = r.basis(row + 1, a);
            for (Eigen::Index b = a; b < n; ++b) {
                col[b] += xa * r.basis(row, b) + ya * r.basis(row + 1, b);
            }
        }
        for (Eigen::Index b = a + 1; b < n; ++b) f.gram(a, b) = col[b];
    }
}

void BlendshapeSolver::solveRegion(Region& r, Fit& f, std::span<const Vec2> positions,
                                    std::span<const MarkerObservation> observations) {
    const std::size_t m = r.markers.size();
    const Eigen::Index n = r.basis.cols();
    bool changed = false;
    for (std::size_t i = 0; i < m && !changed; ++i) {
        changed = (f.lost_mask[i] != 0) != isLost(observations, r.markers[i]);
    }
    if (changed) rebuildGram(r, f, observations);

    // O over tracked rows; lost rows are zero so they drop out of B^T O and the residual.
    int rows = 0;
    for (std::size_t i = 0; i < m; ++i) {
        const auto row = static_cast<Eigen::Index>(2 * i);
        const int mk = r.markers[i];
        const bool lost = f.lost_mask[i] != 0;
        r.offset(row) = lost ? 0.0 : static_cast<double>(positions[mk].x) - rest_[mk].x;
        r.offset(row + 1) = lost ? 0.0 : static_cast<double>(positions[mk].y) - rest_[mk].y;
        rows += lost ? 0 : 2;
    }
    r.rows = rows;
    // B^T O by Eigen's matrix-vector product (a dot product a column, in several independent
    // sums, where a single running sum is one chain of dependent additions per blendshape).
    // No temporary: O is contiguous.
    r.rhs.noalias() = r.basis.transpose() * r.offset;
    f.nnls.solve(f.gram, r.rhs, r.w);

    // B w column by column (contiguous, vectorised; each row sums its terms in the same
    // order as a row-wise dot product).
    const Eigen::Index rows_all = r.basis.rows();
    double* const fit = r.fit.data();
    for (Eigen::Index row = 0; row < rows_all; ++row) fit[row] = 0.0;
    for (Eigen::Index k = 0; k < n; ++k) {
        const double* const col = r.basis.col(k).data();
        const double wk = r.w(k);
        for (Eigen::Index row = 0; row < rows_all; ++row) fit[row] += col[row] * wk;
    }
}

void BlendshapeSolver::solve(std::span<const Vec2> positions,
                             std::span<const MarkerObservation> observations,
                             std::span<float> weights, std::span<float> residuals) {
    assert(positions.size() >= rest_.size());
    for (std::size_t ri = 0; ri < regions_.size(); ++ri) {
        Region& r = regions_[ri];
        solveRegion(r, r.solving, positions, observations);
        // The residual over the tracked rows.
        const double* const fit = r.fit.data();
        double sq = 0.0;
        for (std::size_t i = 0; i < r.markers.size(); ++i) {
            if (r.solving.lost_mask[i]) continue;
            for (Eigen::Index row = 2 * static_cast<Eigen::Index>(i), e = row + 2; row < e; ++row) {
                const double f = fit[row];
                sq += (r.offset(row) - f) * (r.offset(row) - f);
            }
        }
        if (ri < residuals.size()) {
            residuals[ri] = r.rows > 0 ? static_cast<float>(std::sqrt(sq / r.rows)) : 0.0F;
        }
        for (Eigen::Index k = 0; k < r.basis.cols(); ++k) {
            const auto j = static_cast<std::size_t>(r.blendshapes[k]);
            if (j < weights.size()) weights[j] = static_cast<float>(std::clamp(r.w(k), 0.0, 1.0));
        }
    }
}

void BlendshapeSolver::predict(std::span<const Vec2> positions,
                               std::span<const MarkerObservation> observations,
                               std::span<Vec2> predicted) {
    assert(positions.size() >= rest_.size() && predicted.size() >= rest_.size());
    for (Vec2& p : predicted) p = Vec2{NAN, NAN};
    for (Region& r : regions_) {
        solveRegion(r, r.predicting, positions, observations);
        if (r.rows == 0) continue;  // nothing tracked in the region: no prediction
        // What the model does not explain, on average over the tracked markers (the head or
        // helmet moving, a pose between calibrated ones), moves every prediction alike.
        double ex = 0.0, ey = 0.0;
        for (std::size_t i = 0; i < r.markers.size(); ++i) {
            if (r.predicting.lost_mask[i]) continue;
            const auto row = static_cast<Eigen::Index>(2 * i);
            ex += r.offset(row) - r.fit(row);
            ey += r.offset(row + 1) - r.fit(row + 1);
        }
        const double tracked = r.rows / 2.0;
        ex /= tracked;
        ey /= tracked;
        for (std::size_t i = 0; i < r.markers.size(); ++i) {
            const auto row = static_cast<Eigen::Index>(2 * i);
            const auto mk = static_cast<std::size_t>(r.markers[i]);
            predicted[mk] = Vec2{static_cast<float>(rest_[mk].x + r.fit(row) + ex),
                                 static_cast<float>(rest_[mk].y + r.fit(row + 1) + ey)};
        }
    }
}

}  // namespace facebox
