// makeCamera: the camera for a `camera.source` string (SPEC section 2). The one place that
// maps source strings to backends; a new backend (libcamera:) adds one branch here.
#include <string>

#include "hal/camera.hpp"
#include "hal/camera_source.hpp"
#include "hal/frame_source.hpp"
#include "hal/libcamera_camera.hpp"
#include "hal/source_camera.hpp"
#include "hal/v4l2_camera.hpp"
#include "hal/v4l2_logic.hpp"
#include "pipeline/error.hpp"

namespace facebox {


std::unique_ptr<Camera> makeCamera(const CameraConfig& config, const Layout* layout,
                                   const CameraOptions& options) {
    const CameraSource source = CameraSource::parseOrThrow(config.source);
    const std::string& spec = config.source;
    if (source.kind == CameraSource::Kind::V4l2) {
        if (v4l2::fourccFromName(config.pixel_format) == 0) {
            throw Error("camera.pixel_format \"" + config.pixel_format +
                        "\": expected \"YUYV\" or \"MJPG\"");
        }
        return std::make_unique<V4l2Camera>(v4l2Settings(config, options));
    }
    if (source.kind == CameraSource::Kind::Libcamera) {
        if (config.pixel_format != "YUYV") {
            throw Error("camera.pixel_format \"" + config.pixel_format +
                        "\" is for v4l2: sources; libcamera: picks YUYV, NV12, YUV420 or YUV422 "
                        "itself (leave pixel_format out)");
        }
        return std::make_unique<LibcameraCamera>(libcameraSettings(config));
    }
    const bool demo = source.isDemo();
    if (demo && layout == nullptr) throw Error("demo: needs a layout to render");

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
    return std::make_unique<SourceCamera>([source, so] { return openSource(source, so); },
                                          settings);
}

}  // namespace facebox
