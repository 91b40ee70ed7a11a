// A rendered checkerboard seen through the rig synth's camera (`facebox synth --rig DIR
// --checkerboard 9x6`): footage with a known lens for a lens calibration command (issue 12,
// item 3: `facebox lens`), and the true image positions of the board's inner corners.
//
// The board is a plane of (cols + 1) x (rows + 1) squares of `square_m` with a white margin of
// one square, black in the top-left corner, moving smoothly in front of the camera (yaw and
// pitch up to ~30 degrees, shifted so that the corners reach the frame's edges, where the
// distortion is largest). Each pixel corner is undistorted (the inverse of RigCamera::project,
// iterated as cv::undistortPoints does) and its ray meets the board; 2x2 sub-samples per pixel
// give the grey level (Y; chroma neutral), with Gaussian sensor noise.
#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <span>
#include <vector>

#include "hal/synth/rig_render.hpp"
#include "pipeline/types.hpp"

namespace facebox::synth {

struct Checkerboard {
    int cols = 9;  // inner corners across
    int rows = 6;  // inner corners down
    double square_m = 0.02;
};

class CheckerboardRenderer {
  public:
    CheckerboardRenderer(const RigCamera& camera, const Checkerboard& board, double noise_sigma,
                         std::uint64_t seed);

    // Frame i at `fps`: YUYV into dst; corners (cols * rows, row by row from the corner nearest
    // the board's black top-left square): their true pixel positions.
    void render(int frame, double fps, std::span<std::uint8_t> dst, std::span<Vec2> corners) const;

  private:
    // Board pose at time t: rotation (board to camera) and the board centre in camera space.
    void pose(double t, Eigen::Matrix3d& r, Eigen::Vector3d& centre) const;
    [[nodiscard]] Eigen::Vector2d undistort(double u, double v) const;

    RigCamera camera_;
    Checkerboard board_;
    double noise_sigma_;
    std::uint64_t seed_;
};

}  // namespace facebox::synth
