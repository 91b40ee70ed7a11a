// `facebox devices`: what libcamera sees (see libcamera_camera.hpp).
#include "hal/libcamera_camera.hpp"
#include "hal/libcamera_stream.hpp"

namespace facebox {

using namespace libcam_detail;

std::vector<LibcameraCameraInfo> listLibcameraCameras(std::string& error) {
    error.clear();
    const auto manager = LibcameraManagerRef::acquire(error);
    if (!manager) return {};
    std::vector<LibcameraCameraInfo> out;
    for (const std::shared_ptr<lc::Camera>& camera : manager->get().cameras()) {
        LibcameraCameraInfo info;
        info.id = camera->id();
        info.model = cameraModel(*camera);
        auto config = camera->generateConfiguration({lc::StreamRole::VideoRecording});
        if (!config || config->empty()) {
            config = camera->generateConfiguration({lc::StreamRole::Viewfinder});
        }
        if (config && !config->empty()) info.formats = describeFormats(config->at(0).formats());
        out.push_back(std::move(info));
    }
    return out;
}

}  // namespace facebox
