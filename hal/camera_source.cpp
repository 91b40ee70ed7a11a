// CameraSource::parse: the one reading of a source string (hal/camera_source.hpp).
#include "hal/camera_source.hpp"

#include <charconv>

#include "hal/libcamera_logic.hpp"
#include "hal/v4l2_logic.hpp"
#include "pipeline/error.hpp"
#include "pipeline/limits.hpp"
#include "pipeline/text.hpp"

namespace facebox {
namespace {

bool parseInt(std::string_view s, int& out) {
    const auto* end = s.data() + s.size();
    const auto r = std::from_chars(s.data(), end, out);
    return r.ec == std::errc() && r.ptr == end;
}

bool startsWith(std::string_view text, std::string_view prefix) {
    return text.substr(0, prefix.size()) == prefix;
}

}  // namespace

std::optional<CameraSource> CameraSource::parse(std::string_view text, std::string& error) {
    CameraSource s;
    s.spec = std::string(text);
    if (text.empty()) {
        error = "empty camera source";
        return std::nullopt;
    }
    if (hasControlCharacter(text)) {
        error = "bad source " + quote(text) + ": contains a control character";
        return std::nullopt;
    }
    if (text == "demo:" || text == "demo") {
        s.kind = Kind::Demo;
        return s;
    }
    if (startsWith(text, "v4l2:")) {
        s.kind = Kind::V4l2;
        if (!v4l2::parseV4l2Source(s.spec, error)) return std::nullopt;
        return s;
    }
    if (startsWith(text, "libcamera:")) {
        s.kind = Kind::Libcamera;
        if (!libcam::parseLibcameraSource(s.spec, error)) return std::nullopt;
        return s;
    }
    if (startsWith(text, "yuyv:")) {
        // yuyv:PATH@WIDTHxHEIGHT; the path itself may contain '@', the size is after the last.
        s.kind = Kind::Yuyv;
        const std::string_view body = text.substr(5);
        const auto at = body.rfind('@');
        const auto x = at == std::string_view::npos ? std::string_view::npos : body.find('x', at);
        if (at == std::string_view::npos || x == std::string_view::npos || at == 0 ||
            !parseInt(body.substr(at + 1, x - at - 1), s.width) ||
            !parseInt(body.substr(x + 1), s.height)) {
            error = "bad source '" + s.spec + "': expected yuyv:PATH@WIDTHxHEIGHT";
            return std::nullopt;
        }
        s.path = std::string(body.substr(0, at));
        return s;
    }
    s.kind = Kind::File;
    s.path = s.spec;
    return s;
}

CameraSource CameraSource::parseOrThrow(std::string_view text) {
    std::string error;
    auto s = parse(text, error);
    if (!s) throw Error(error);
    return *s;
}

std::string CameraSource::text() const {
    return kind == Kind::Demo ? "demo:" : spec;
}

}  // namespace facebox
