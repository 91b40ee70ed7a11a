// Lens correction as the pipeline sees it: an interface, no maths. The OpenCV implementation
// (pinhole and fisheye models, [camera.lens]) is hal/lens.hpp; pipeline/ stays Eigen and std.
//
// Two coordinate spaces, both in pixels:
//  - image space: where the dots are in the picture (distorted). The tracker's windows, the
//    layout's `at`, FrameResult::markers and everything drawn on a frame live here.
//  - undistorted space: the same camera matrix without the distortion (OpenCV's
//    undistortPoints with P = K), so figures stay in pixels. Smoothing, helmet slip, the
//    calibration profile (rest and basis) and the solver live here.
// Without a lens the two are the same and the pipeline does exactly what it did before.
#pragma once

#include <cstddef>
#include <span>

#include "pipeline/types.hpp"

namespace facebox {

class Lens {
public:
    virtual ~Lens() = default;

    // Buffers for calls of up to n points, sized here (the Pipeline calls it at construction
    // with its marker count), so that the per-frame calls below allocate nothing.
    virtual void reserve(std::size_t n) = 0;

    // Image pixels -> undistorted pixels. in.size() == out.size() <= the reserved count; in
    // and out may be the same points.
    virtual void undistort(std::span<const Vec2> in, std::span<Vec2> out) = 0;

    // Undistorted pixels -> image pixels (to place search windows where the model predicts a
    // dot). A non-finite point (no prediction) stays non-finite.
    virtual void distort(std::span<const Vec2> in, std::span<Vec2> out) const = 0;
};

}  // namespace facebox
