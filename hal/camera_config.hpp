// The camera's settings ([camera] of facebox.toml, SPEC section 3) as the camera backends take
// them. hal/ owns the struct; firmware-app/config fills it from the file (layers run one way:
// pipeline/ <- hal/ <- firmware-app/).
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace facebox {

struct CameraConfig {
    std::string source = "demo:";
    int width = 1280;
    int height = 720;
    double fps = 30.0;
    std::string pixel_format = "YUYV";  // "YUYV" | "MJPG"
    // [camera.controls], in file order: V4L2 control name -> value.
    std::vector<std::pair<std::string, std::int64_t>> controls;
    int controls_line = 0;  // line of [camera.controls], for errors raised when applying them
};

}  // namespace facebox
