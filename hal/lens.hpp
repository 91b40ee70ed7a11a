// The lens correction of [camera.lens] with OpenCV calib3d (pipeline/lens.hpp's Lens): the
// pinhole model (cv::undistortPoints, distortion k1, k2, p1, p2, k3) or the fisheye model
// (cv::fisheye::undistortPoints, k1..k4). Undistorted points are in pixels of the same camera
// matrix (P = K). The forward direction (distort) is written out by hand: cv::projectPoints
// wants 3-D points and a pose and allocates inside, and this is the formula OpenCV documents
// (and the rig synth renders with).
#pragma once

#include <opencv2/core.hpp>

#include <memory>
#include <string>

#include "hal/camera_config.hpp"
#include <optional>
#include <string>

#include "pipeline/lens.hpp"

namespace facebox {

class OpenCvLens final : public Lens {
public:
    explicit OpenCvLens(const LensConfig& config);

    void reserve(std::size_t n) override;
    void undistort(std::span<const Vec2> in, std::span<Vec2> out) override;
    void distort(std::span<const Vec2> in, std::span<Vec2> out) const override;

    [[nodiscard]] const LensConfig& config() const { return config_; }
    // One point through the model's forward formula (distort() per point).
    [[nodiscard]] Vec2 distortPoint(Vec2 undistorted) const;

private:
    LensConfig config_;
    cv::Matx33d k_;
    cv::Matx<double, 1, 5> d_pinhole_;
    cv::Matx<double, 1, 4> d_fisheye_;
    // cv::undistortPoints is called on these (continuous 2-channel float), sized by reserve():
    // the input copied in, the output copied out, so a call allocates nothing.
    cv::Mat src_, dst_;
};

// The lens of a camera config, or nullptr when it has none.
std::unique_ptr<OpenCvLens> makeLens(const CameraConfig& camera);

// "pinhole" / "fisheye".
const char* lensModelName(LensConfig::Model model);

// The [camera.lens] block as TOML text (what `facebox lens` prints and check-config shows).
std::string lensToml(const LensConfig& lens);
// One line naming a camera's lens correction, model and every coefficient ("none" without a
// [camera.lens]): what a profile records it was calibrated through, so a profile is not used
// through another lens (its positions are in the space of the lens it was made with).
std::string lensFingerprint(const std::optional<LensConfig>& lens);

}  // namespace facebox
