// The rendered checkerboard (checkerboard.hpp).
#include "hal/synth/checkerboard.hpp"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <vector>

#include "hal/synth/random.hpp"
#include "pipeline/error.hpp"

namespace facebox::synth {
namespace {

constexpr double kTwoPi = 6.283185307179586;
constexpr double kDistance = 0.34;  // board centre from the camera, metres
constexpr float kWhite = 225.0F;
constexpr float kBlack = 25.0F;

}  // namespace

CheckerboardRenderer::CheckerboardRenderer(const RigCamera& camera, const Checkerboard& board,
                                           double noise_sigma, std::uint64_t seed)
    : camera_(camera), board_(board), noise_sigma_(noise_sigma), seed_(seed) {
    if (board.cols < 2 || board.rows < 2 || board.cols > 100 || board.rows > 100 ||
        !(board.square_m > 0.0)) {
        throw Error("checkerboard: needs 2 to 100 inner corners each way and a square > 0");
    }
    camera_.slip_dx = camera_.slip_dy = camera_.slip_deg = 0.0;
}

void CheckerboardRenderer::pose(double t, Eigen::Matrix3d& r, Eigen::Vector3d& centre) const {
    const double yaw = 0.5 * std::sin(kTwoPi * t / 4.0);
    const double pitch = 0.45 * std::sin(kTwoPi * t / 3.1 + 1.0);
    const double roll = 0.2 * std::sin(kTwoPi * t / 5.3);
    r = (Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitZ()) *
         Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitY()) *
         Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitX()))
            .toRotationMatrix();
    centre = {0.09 * std::sin(kTwoPi * t / 2.3), 0.05 * std::sin(kTwoPi * t / 2.9 + 0.5),
              kDistance + 0.05 * std::sin(kTwoPi * t / 3.7)};
}

// Normalised pinhole coordinates of a pixel: the distortion inverted by fixed-point iteration.
Eigen::Vector2d CheckerboardRenderer::undistort(double u, double v) const {
    const double f = camera_.fx();
    const double xd = (u - camera_.cx()) / f;
    const double yd = (v - camera_.cy()) / f;
    const auto [k1, k2, p1, p2, k3] = camera_.lens;
    double x = xd;
    double y = yd;
    for (int i = 0; i < 10; ++i) {
        const double r2 = x * x + y * y;
        const double radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        const double dx = 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
        const double dy = p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
        x = (xd - dx) / radial;
        y = (yd - dy) / radial;
    }
    return {x, y};
}

void CheckerboardRenderer::render(int frame, double fps, std::span<std::uint8_t> dst,
                                  std::span<Vec2> corners) const {
    const int w = camera_.width;
    const int h = camera_.height;
    if (dst.size() < static_cast<std::size_t>(w) * h * 2 ||
        corners.size() < static_cast<std::size_t>(board_.cols) * board_.rows) {
        throw Error("checkerboard: buffers too small");
    }
    Eigen::Matrix3d r;
    Eigen::Vector3d c;
    pose(frame / fps, r, c);
    const Eigen::Vector3d normal = r.col(2);
    const double s = board_.square_m;
    // Board coordinates: origin at the board's centre, x along its columns, y down its rows.
    const double half_w = (board_.cols + 1) * s / 2.0;
    const double half_h = (board_.rows + 1) * s / 2.0;
    for (int j = 0; j < board_.rows; ++j) {
        for (int i = 0; i < board_.cols; ++i) {
            const Eigen::Vector3d p =
                c + r * Eigen::Vector3d(-half_w + (i + 1) * s, -half_h + (j + 1) * s, 0.0);
            const Vec2 q = camera_.project(p.cast<float>());
            corners[static_cast<std::size_t>(j) * board_.cols + i] = q;
        }
    }
    // Board coordinates (in squares from the board's top-left) at every pixel corner, one
    // undistortion each; the 2x2 sub-samples of a pixel interpolate between its four corners
    // (the mapping is smooth over a pixel).
    const auto gw = static_cast<std::size_t>(w) + 1;
    std::vector<Eigen::Vector2d> grid(gw * (static_cast<std::size_t>(h) + 1));
    for (int y = 0; y <= h; ++y) {
        for (int x = 0; x <= w; ++x) {
            const Eigen::Vector2d n = undistort(x - 0.5, y - 0.5);
            const Eigen::Vector3d ray(n.x(), n.y(), 1.0);
            const double denom = ray.dot(normal);
            Eigen::Vector2d b(-1e9, -1e9);
            if (denom > 1e-9) {
                const Eigen::Vector3d hit = ray * (c.dot(normal) / denom);
                const Eigen::Vector3d l = r.transpose() * (hit - c);
                b = {(l.x() + half_w) / s, (l.y() + half_h) / s};
            }
            grid[static_cast<std::size_t>(y) * gw + x] = b;
        }
    }
    auto grey = [&](const Eigen::Vector2d& b) {
        if (b.x() < -1.0 || b.y() < -1.0 || b.x() > board_.cols + 2.0 || b.y() > board_.rows + 2.0)
            return 60.0F;
        if (b.x() < 0.0 || b.y() < 0.0 || b.x() > board_.cols + 1.0 || b.y() > board_.rows + 1.0)
            return kWhite;
        const bool black =
            ((static_cast<int>(std::floor(b.x())) + static_cast<int>(std::floor(b.y()))) % 2) == 0;
        return black ? kBlack : kWhite;
    };
    Rng rng(mix64(seed_ ^ mix64(static_cast<std::uint64_t>(frame) + 0xC4E55ULL)));
    for (int y = 0; y < h; ++y) {
        for (int x = 0; x < w; ++x) {
            const Eigen::Vector2d& a00 = grid[static_cast<std::size_t>(y) * gw + x];
            const Eigen::Vector2d& a10 = grid[static_cast<std::size_t>(y) * gw + x + 1];
            const Eigen::Vector2d& a01 = grid[static_cast<std::size_t>(y + 1) * gw + x];
            const Eigen::Vector2d& a11 = grid[static_cast<std::size_t>(y + 1) * gw + x + 1];
            float g = 0.0F;
            for (const double fy : {0.25, 0.75}) {
                for (const double fx : {0.25, 0.75}) {
                    g += grey((1 - fy) * ((1 - fx) * a00 + fx * a10) +
                              fy * ((1 - fx) * a01 + fx * a11));
                }
            }
            g /= 4.0F;
            const std::size_t at = (static_cast<std::size_t>(y) * w + x) * 2;
            const double luma = 16.0 + 219.0 * g / 255.0 + noise_sigma_ * rng.gaussian();
            dst[at] = static_cast<std::uint8_t>(std::clamp(std::lround(luma), 0L, 255L));
            dst[at + 1] = static_cast<std::uint8_t>(
                std::clamp(std::lround(128.0 + noise_sigma_ * rng.gaussian()), 0L, 255L));
        }
    }
}

}  // namespace facebox::synth
