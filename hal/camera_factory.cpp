// makeCamera: the camera for a `camera.source` string (SPEC section 2). The one place that
// maps source strings to backends; a new backend (libcamera:) adds one branch here.
#include <string>

#include "hal/camera.hpp"
#include "hal/frame_source.hpp"
#include "hal/libcamera_camera.hpp"
#include "hal/source_camera.hpp"
#include "hal/v4l2_camera.hpp"
#include "hal/v4l2_logic.hpp"
#include "pipeline/error.hpp"

namespace facebox {

namespace {

bool isDemo(const std::string& spec) {
    return spec == "demo:" || spec == "demo";
}

// yuyv:PATH@WIDTHxHEIGHT must at least have its size part; the file itself is open()'s job.
void checkYuyvSpec(const std::string& spec) {
    const auto at = spec.rfind('@');
    if (at == std::string::npos || at <= 5 || spec.find('x', at) == std::string::npos) {
        throw Error("bad source '" + spec + "': expected yuyv:PATH@WIDTHxHEIGHT");
    }
}

}  // namespace

std::unique_ptr<Camera> makeCamera(const CameraConfig& config, const Layout* layout,
                                   const CameraOptions& options) {
    const std::string& spec = config.source;
    if (spec.rfind("v4l2:", 0) == 0) {
        std::string error;
        if (!v4l2::parseV4l2Source(spec, error)) throw Error(error);
        if (v4l2::fourccFromName(config.pixel_format) == 0) {
            throw Error("camera.pixel_format \"" + config.pixel_format +
                        "\": expected \"YUYV\" or \"MJPG\"");
        }
        return std::make_unique<V4l2Camera>(v4l2Settings(config, options));
    }
    if (spec.rfind("libcamera:", 0) == 0) {
        std::string error;
        if (!libcam::parseLibcameraSource(spec, error)) throw Error(error);
        if (config.pixel_format != "YUYV") {
            throw Error("camera.pixel_format \"" + config.pixel_format +
                        "\" is for v4l2: sources; libcamera: picks YUYV, NV12, YUV420 or YUV422 "
                        "itself (leave pixel_format out)");
        }
        return std::make_unique<LibcameraCamera>(libcameraSettings(config));
    }
    if (spec.empty()) throw Error("empty camera source");
    const bool demo = isDemo(spec);
    if (demo && layout == nullptr) throw Error("demo: needs a layout to render");
    if (spec.rfind("yuyv:", 0) == 0) checkYuyvSpec(spec);

    SourceOptions so;
    so.layout = layout;
    so.width = config.width;
    so.height = config.height;
    so.fps = config.fps;
    so.realtime = false;  // SourceCamera paces; the demo must not sleep as well
    so.loop = true;
    so.seed = options.demo_seed;
    SourceCameraSettings settings;
    settings.backend = demo ? "demo" : "replay";
    settings.source = spec;
    settings.fps = config.fps;
    settings.width = config.width;
    settings.height = config.height;
    return std::make_unique<SourceCamera>([spec, so] { return openSource(spec, so); }, settings);
}

}  // namespace facebox
