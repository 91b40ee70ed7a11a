// OpenCvLens (hal/lens.hpp): [camera.lens] through OpenCV calib3d.
#include "hal/lens.hpp"

#include <opencv2/calib3d.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "pipeline/error.hpp"

namespace facebox {
namespace {

// undistortPoints iterates a fixed point; its default (5 iterations) leaves a few tenths of
// a pixel at the corners of a k1 = -0.25 lens. Until the reprojection is within a thousandth
// of a pixel instead: 40 points spread to the frame's corners take ~16 us on the (busy)
// development machine, against ~26 us for 1e-6 px, which nothing needs.
const cv::TermCriteria kCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 50, 1e-3);

}  // namespace

OpenCvLens::OpenCvLens(const LensConfig& config)
    : config_(config),
      k_(config.fx, 0.0, config.cx, 0.0, config.fy, config.cy, 0.0, 0.0, 1.0),
      d_pinhole_(config.k1, config.k2, config.p1, config.p2, config.k3),
      d_fisheye_(config.k1, config.k2, config.k3, config.k4) {
    if (!(config.fx > 0.0) || !(config.fy > 0.0)) throw Error("lens: fx and fy must be > 0");
}

void OpenCvLens::reserve(std::size_t n) {
    const int rows = static_cast<int>(std::max<std::size_t>(n, 1));
    if (src_.rows >= rows) return;
    src_.create(rows, 1, CV_32FC2);
    dst_.create(rows, 1, CV_32FC2);
}

void OpenCvLens::undistort(std::span<const Vec2> in, std::span<Vec2> out) {
    if (in.empty()) return;
    const int n = static_cast<int>(in.size());
    if (src_.rows < n) throw Error("lens: undistort of more points than reserved");
    // Row views of the reserved buffers: headers on the stack, no allocation; undistortPoints
    // finds the output already of the right size and type and writes into it.
    cv::Mat src = src_.rowRange(0, n);
    cv::Mat dst = dst_.rowRange(0, n);
    auto* s = src.ptr<cv::Vec2f>();
    for (int i = 0; i < n; ++i) {
        const Vec2 p = in[static_cast<std::size_t>(i)];
        s[i] = cv::Vec2f(p.x, p.y);
    }
    const auto* d = dst.ptr<cv::Vec2f>();
    if (config_.model == LensConfig::Model::Fisheye) {
        cv::fisheye::undistortPoints(src, dst, k_, d_fisheye_, cv::noArray(), k_, kCriteria);
        for (int i = 0; i < n; ++i) out[static_cast<std::size_t>(i)] = Vec2{d[i][0], d[i][1]};
    } else {
        // Without P: OpenCV 4.6's undistortPoints allocates (twice a call) to apply a P, and
        // nothing without one. The normalised points times K is what P = K gives.
        cv::undistortPoints(src, dst, k_, d_pinhole_, cv::noArray(), cv::noArray(), kCriteria);
        const auto& c = config_;
        for (int i = 0; i < n; ++i) {
            out[static_cast<std::size_t>(i)] = Vec2{static_cast<float>(c.fx * d[i][0] + c.cx),
                                                    static_cast<float>(c.fy * d[i][1] + c.cy)};
        }
    }
}

Vec2 OpenCvLens::distortPoint(Vec2 p) const {
    if (!std::isfinite(p.x) || !std::isfinite(p.y)) return p;
    const LensConfig& c = config_;
    const double x = (p.x - c.cx) / c.fx;
    const double y = (p.y - c.cy) / c.fy;
    double xd = 0.0, yd = 0.0;
    if (c.model == LensConfig::Model::Fisheye) {
        // cv::fisheye: theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8)
        // with theta = atan(r), the point moved along its ray to radius theta_d.
        const double r = std::sqrt(x * x + y * y);
        const double t = std::atan(r);
        const double t2 = t * t;
        const double td = t * (1.0 + t2 * (c.k1 + t2 * (c.k2 + t2 * (c.k3 + t2 * c.k4))));
        const double s = r > 1e-12 ? td / r : 1.0;
        xd = x * s;
        yd = y * s;
    } else {
        // OpenCV's pinhole distortion (k1, k2, k3 radial; p1, p2 tangential).
        const double r2 = x * x + y * y;
        const double radial = 1.0 + r2 * (c.k1 + r2 * (c.k2 + r2 * c.k3));
        xd = x * radial + 2.0 * c.p1 * x * y + c.p2 * (r2 + 2.0 * x * x);
        yd = y * radial + c.p1 * (r2 + 2.0 * y * y) + 2.0 * c.p2 * x * y;
    }
    return {static_cast<float>(c.fx * xd + c.cx), static_cast<float>(c.fy * yd + c.cy)};
}

void OpenCvLens::distort(std::span<const Vec2> in, std::span<Vec2> out) const {
    for (std::size_t i = 0; i < in.size(); ++i) out[i] = distortPoint(in[i]);
}

std::unique_ptr<OpenCvLens> makeLens(const CameraConfig& camera) {
    if (!camera.lens) return nullptr;
    return std::make_unique<OpenCvLens>(*camera.lens);
}

const char* lensModelName(LensConfig::Model model) {
    return model == LensConfig::Model::Fisheye ? "fisheye" : "pinhole";
}

std::string lensToml(const LensConfig& lens) {
    auto line = [](const char* key, double v) {
        char b[96];
        std::snprintf(b, sizeof b, "%s = %.9g\n", key, v);
        return std::string(b);
    };
    std::string t = "[camera.lens]\nmodel = \"" + std::string(lensModelName(lens.model)) + "\"\n";
    t += line("fx", lens.fx) + line("fy", lens.fy) + line("cx", lens.cx) + line("cy", lens.cy);
    t += line("k1", lens.k1) + line("k2", lens.k2);
    if (lens.model == LensConfig::Model::Fisheye) {
        t += line("k3", lens.k3) + line("k4", lens.k4);
    } else {
        t += line("p1", lens.p1) + line("p2", lens.p2) + line("k3", lens.k3);
    }
    return t;
}

std::string lensFingerprint(const std::optional<LensConfig>& lens) {
    if (!lens) return "none";
    const LensConfig& l = *lens;
    char b[400];
    if (l.model == LensConfig::Model::Fisheye) {
        std::snprintf(b, sizeof b,
                      "fisheye fx=%.9g fy=%.9g cx=%.9g cy=%.9g k1=%.9g k2=%.9g k3=%.9g k4=%.9g",
                      l.fx, l.fy, l.cx, l.cy, l.k1, l.k2, l.k3, l.k4);
    } else {
        std::snprintf(b, sizeof b,
                      "pinhole fx=%.9g fy=%.9g cx=%.9g cy=%.9g k1=%.9g k2=%.9g p1=%.9g p2=%.9g "
                      "k3=%.9g",
                      l.fx, l.fy, l.cx, l.cy, l.k1, l.k2, l.p1, l.p2, l.k3);
    }
    return b;
}

}  // namespace facebox
