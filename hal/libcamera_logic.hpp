// The libcamera backend's pure decisions (hal/libcamera_camera.hpp): source strings, the
// camera to open, the pixel format to ask for, plane layouts, control names and values, the
// frame duration for camera.fps. Free functions without libcamera or a camera: unit-tested
// alone (tests/unit/test_camera_libcamera.cpp).
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "hal/camera.hpp"

namespace facebox {

namespace libcam {

// camera.source "libcamera:0" (index) or "libcamera:/base/..." (camera id).
struct LibcameraSource {
    std::optional<std::size_t> index;  // set for an all-digits spec
    std::string id;                    // set otherwise
};
// The parsed source, or nullopt with `error` set ("libcamera:" alone, stray spaces).
std::optional<LibcameraSource> parseLibcameraSource(const std::string& spec, std::string& error);

// The position of the wanted camera in `ids` (CameraManager order), or nullopt with a
// NoDevice message naming the ids that exist ("libcamera sees no camera" when none).
std::optional<std::size_t> findCamera(const LibcameraSource& source,
                                      const std::vector<std::string>& ids, const std::string& spec,
                                      std::string& error);

// libcamera's format name (PixelFormat::toString) -> the pipeline's layout, if it reads it:
// "YUYV" -> Yuyv, "NV12" -> Nv12, "YUV420" -> Yuv420p, "YUV422" -> Yuv422p.
std::optional<PixelFormat> pixelFormatFromName(std::string_view name);
// RGB888 / BGR888 (libcamera's names: bytes B,G,R / R,G,B in memory), read by conversion.
bool isRgbFormat(std::string_view name);
// The offered formats facebox reads, best first: YUYV, NV12, YUV420, YUV422, RGB888, BGR888.
std::vector<std::string> preferredFormats(const std::vector<std::string>& offered);

// Where the planes of one frame lie in a contiguous buffer whose first plane has `stride`
// bytes per line (libcamera's StreamConfiguration::stride); chroma strides follow from it.
// `format` is the buffer's layout: for RGB, pass Yuyv (one plane of `stride` x height).
struct PlaneLayout {
    int count = 1;
    int stride[3] = {0, 0, 0};
    std::size_t offset[3] = {0, 0, 0};  // from the start of plane 0
    std::size_t bytes[3] = {0, 0, 0};   // stride * rows
};
PlaneLayout planeLayout(PixelFormat format, int width, int height, int stride);

// One entry of camera->controls(), reduced to what a config value needs.
struct ControlDesc {
    std::string name;    // libcamera's: "ExposureTime", "AeEnable"
    std::string type;    // "bool", "byte", "int32", "int64", "float"; others ("rectangle", ...)
    bool array = false;  // ColourGains, FrameDurationLimits, ...: not settable from the config
    std::optional<double> minimum;
    std::optional<double> maximum;
    std::optional<double> default_value;
    std::vector<double> values;  // the only valid values, when the camera enumerates them
};
// A control by name, ASCII case-insensitively ("exposuretime" finds ExposureTime).
const ControlDesc* findControl(const std::vector<ControlDesc>& controls, std::string_view name);
// Can the integer config value be set on this control? nullopt if yes, else why not.
std::optional<std::string> checkControlValue(const ControlDesc& control, std::int64_t value);
// "[camera.controls] line 12: libcamera camera X has no control "foo"; its controls are: ..."
std::string unknownControlMessage(std::string_view name, const std::vector<ControlDesc>& controls,
                                  const std::string& device, int line);

// A control value as messages and `facebox devices` print it (shortest form: 1, 0.5, 1e+06).
std::string num(double v);

// camera.fps -> FrameDurationLimits microseconds, kept within the camera's limits (0 = none).
std::int64_t frameDurationUs(double fps, std::int64_t min_us, std::int64_t max_us);

}  // namespace libcam

}  // namespace facebox
