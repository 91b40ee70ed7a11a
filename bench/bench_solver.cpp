// Micro-benchmarks of the blendshape solve: Lawson-Hanson NNLS on one region's normal
// equations, and BlendshapeSolver::solve() over all regions (B^T O, NNLS, residual, clamp).
//
//  - Solve/18bs_2regions: 40 markers, "upper" 10 markers / 4 blendshapes, "lower" 30 / 14
//    (the target case).
//  - Solve/52bs_2regions: 50 markers, "lower" 40 markers / 40 blendshapes, "upper" 10 / 12.
//  - Solve/52bs_lost_set_changing: as above, but one marker is lost every other frame, so the
//    region's normal equations are rebuilt every frame (the worst case, not the usual one).
//  - Nnls/<n>/{warm,cold}: one region's NNLS alone (n = 14 and 40), warm-started from the
//    previous frame's passive set as the solver does, or from scratch.
//
// The scenes are bench/scene.hpp's face model with an exact calibration (makeProfile from
// rest + each blendshape at weight 1; random, well-conditioned displacements). Positions are
// the model's, periodic over 256 frames, plus 0.05 px of tracker noise, weights zero about half
// the time, so the NNLS active set changes as it would.
#include <benchmark/benchmark.h>

#include <Eigen/Core>
#include <vector>

#include "bench/scene.hpp"
#include "hal/synth/random.hpp"
#include "pipeline/calibration.hpp"
#include "pipeline/nnls.hpp"
#include "pipeline/solver.hpp"

namespace facebox::bench {
namespace {

SceneSpec solverSpec(int blendshapes) {
    SceneSpec spec;
    spec.render = false;
    spec.frames = 256;
    if (blendshapes == 52) {
        spec.markers = 50;
        spec.upper_markers = 10;
        spec.upper_shapes = 12;
        spec.lower_shapes = 40;
    }  // else the defaults: 40 markers, 10 + 30, 4 + 14 blendshapes
    return spec;
}

// Tracked positions: the truth plus Gaussian noise of `sigma` px.
std::vector<std::vector<Vec2>> noisyPositions(const Scene& s, double sigma) {
    synth::Rng rng(11);
    std::vector<std::vector<Vec2>> p = s.truth;
    for (auto& frame : p) {
        for (Vec2& v : frame) {
            v = v + Vec2{static_cast<float>(sigma * rng.gaussian()),
                         static_cast<float>(sigma * rng.gaussian())};
        }
    }
    return p;
}

void solveBenchmark(benchmark::State& state, int blendshapes, bool lost_changes) {
    const Scene& s = scene(solverSpec(blendshapes));
    const std::vector<std::vector<Vec2>> positions = noisyPositions(s, 0.05);
    SolverParams params;  // regularization 1e-3, as shipped
    BlendshapeSolver solver(s.layout, params, s.profile);
    std::vector<MarkerObservation> obs(s.layout.markers.size(),
                                       MarkerObservation{{}, 50.0F, false});
    std::vector<float> weights(s.layout.blendshapes.size());
    std::vector<float> residuals(s.layout.regions.size());
    for (const auto& p : positions) solver.solve(p, obs, weights, residuals);  // warm-up
    std::size_t t = 0;
    double error = 0.0;
    for (auto _ : state) {
        if (lost_changes) obs[20].lost = (t & 1) != 0;  // a "lower" marker
        solver.solve(positions[t], obs, weights, residuals);
        benchmark::DoNotOptimize(weights.data());
        benchmark::ClobberMemory();
        if (!lost_changes) {
            for (std::size_t j = 0; j < weights.size(); ++j) {
                error =
                    std::max(error, static_cast<double>(std::abs(weights[j] - s.weights[t][j])));
            }
        }
        t = (t + 1) % positions.size();
    }
    // How far the solved weights are from the truth (ridge bias + noise): a sanity check that
    // the benchmark solves a problem with the right answer.
    if (!lost_changes) state.counters["max_weight_error"] = error;
}

void nnlsBenchmark(benchmark::State& state, int blendshapes, bool warm) {
    const Scene& s = scene(solverSpec(blendshapes));
    const std::vector<std::vector<Vec2>> positions = noisyPositions(s, 0.05);
    // The region with the most blendshapes, set up as BlendshapeSolver does.
    const int region = 1;
    const Eigen::MatrixXd b = regionBasis(s.layout, s.profile, region);
    const std::vector<int> markers = s.layout.regionMarkers(region);
    const double lambda2 = 1e-3 * b.squaredNorm() / static_cast<double>(b.cols());
    Eigen::MatrixXd g = b.transpose() * b;
    g.diagonal().array() += lambda2;
    std::vector<Eigen::VectorXd> rhs;
    for (const auto& p : positions) {
        Eigen::VectorXd o(b.rows());
        for (std::size_t i = 0; i < markers.size(); ++i) {
            const int m = markers[i];
            o(static_cast<Eigen::Index>(2 * i)) = p[m].x - s.profile.rest[m].x;
            o(static_cast<Eigen::Index>(2 * i + 1)) = p[m].y - s.profile.rest[m].y;
        }
        rhs.push_back(b.transpose() * o);
    }
    Nnls nnls(static_cast<int>(b.cols()));
    Eigen::VectorXd w(b.cols());
    for (const auto& r : rhs) nnls.solve(g, r, w, warm);  // warm-up
    std::size_t t = 0;
    std::int64_t solves = 0;
    for (auto _ : state) {
        const NnlsStats st = nnls.solve(g, rhs[t], w, warm);
        benchmark::DoNotOptimize(w.data());
        benchmark::ClobberMemory();
        solves += st.solves;
        t = (t + 1) % rhs.size();
    }
    state.counters["cholesky_solves"] =
        benchmark::Counter(static_cast<double>(solves), benchmark::Counter::kAvgIterations);
}

BENCHMARK_CAPTURE(solveBenchmark, 18bs_2regions, 18, false)->Name("Solve/18bs_2regions");
BENCHMARK_CAPTURE(nnlsBenchmark, 14_warm, 18, true)->Name("Nnls/14/warm");
BENCHMARK_CAPTURE(nnlsBenchmark, 14_cold, 18, false)->Name("Nnls/14/cold");
BENCHMARK_CAPTURE(solveBenchmark, 52bs_2regions, 52, false)->Name("Solve/52bs_2regions");
BENCHMARK_CAPTURE(solveBenchmark, 52bs_lost, 52, true)->Name("Solve/52bs_lost_set_changing");
BENCHMARK_CAPTURE(nnlsBenchmark, 40_warm, 52, true)->Name("Nnls/40/warm");
BENCHMARK_CAPTURE(nnlsBenchmark, 40_cold, 52, false)->Name("Nnls/40/cold");

}  // namespace
}  // namespace facebox::bench
