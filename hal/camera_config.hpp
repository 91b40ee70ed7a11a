// The camera's settings ([camera] of facebox.toml, SPEC section 3) as the camera backends take
// them. hal/ owns the struct; firmware-app/config fills it from the file (layers run one way:
// pipeline/ <- hal/ <- firmware-app/).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace facebox {

// [camera.lens]: the camera's intrinsics and distortion in OpenCV's conventions (what
// `facebox lens` measures). Pinhole: k1, k2, p1, p2, k3 (OpenCV's order; k4 unused). Fisheye
// (cv::fisheye, equidistant): k1..k4 (p1, p2, k3 unused). hal/lens.hpp corrects with it.
struct LensConfig {
    enum class Model : std::uint8_t { Pinhole, Fisheye };
    Model model = Model::Pinhole;
    double fx = 0.0, fy = 0.0, cx = 0.0, cy = 0.0;
    double k1 = 0.0, k2 = 0.0, p1 = 0.0, p2 = 0.0, k3 = 0.0, k4 = 0.0;
};

struct CameraConfig {
    std::string source = "demo:";
    int width = 1280;
    int height = 720;
    double fps = 30.0;
    std::string pixel_format = "YUYV";  // "YUYV" | "MJPG"
    // [camera.controls], in file order: V4L2 control name -> value.
    std::vector<std::pair<std::string, std::int64_t>> controls;
    int controls_line = 0;  // line of [camera.controls], for errors raised when applying them
    // [camera.lens]; none: marker positions are used as the picture gives them.
    std::optional<LensConfig> lens;
};

}  // namespace facebox
