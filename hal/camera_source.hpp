// camera.source (and --input) parsed once into a type (SPEC section 2), so that the camera
// factory, the frame sources and the commands agree on what a string means: "demo" and
// "demo:" are both the demo, everywhere.
//   demo: (or demo)             the synthetic helmet camera
//   v4l2:/dev/videoN, v4l2:usb:VID:PID
//   libcamera:N, libcamera:<camera id>
//   yuyv:PATH@WIDTHxHEIGHT      raw YUYV frames back to back
//   anything else               a video file or an image-sequence pattern (OpenCV)
#pragma once

#include <optional>
#include <string>
#include <string_view>

namespace facebox {

struct CameraSource {
    enum class Kind { Demo, V4l2, Libcamera, Yuyv, File };

    Kind kind = Kind::Demo;
    std::string spec;  // the text as given (v4l2: and libcamera: backends parse their part)
    std::string path;  // Yuyv and File: the file or pattern
    int width = 0;     // Yuyv: the frame size from @WIDTHxHEIGHT
    int height = 0;

    // The parsed source, or nullopt with `error` set to a one-line reason.
    static std::optional<CameraSource> parse(std::string_view text, std::string& error);
    // parse(), throwing facebox::Error on a bad string.
    static CameraSource parseOrThrow(std::string_view text);

    [[nodiscard]] bool isDemo() const { return kind == Kind::Demo; }
    [[nodiscard]] bool isLive() const { return kind == Kind::V4l2 || kind == Kind::Libcamera; }
    // The canonical text: "demo:" for the demo, the given text otherwise.
    [[nodiscard]] std::string text() const;
};

}  // namespace facebox
