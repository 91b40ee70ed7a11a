// Opens a frame source from its SPEC string.
#include "hal/frame_source.hpp"

#include <charconv>

#include "pipeline/error.hpp"

namespace facebox {

std::unique_ptr<FrameSource> openDemoSource(const SourceOptions& options);
std::unique_ptr<FrameSource> openOpenCvSource(const std::string& spec, double fallback_fps);

namespace {

bool parseInt(std::string_view s, int& out) {
    const auto* end = s.data() + s.size();
    const auto r = std::from_chars(s.data(), end, out);
    return r.ec == std::errc() && r.ptr == end;
}

std::unique_ptr<FrameSource> openYuyvSpec(const std::string& spec, const SourceOptions& o) {
    // yuyv:PATH@WIDTHxHEIGHT; the path itself may contain '@', the size is after the last one.
    const std::string body = spec.substr(5);
    const auto at = body.rfind('@');
    const auto x = at == std::string::npos ? std::string::npos : body.find('x', at);
    int w = 0;
    int h = 0;
    if (at == std::string::npos || x == std::string::npos || at == 0 ||
        !parseInt(std::string_view(body).substr(at + 1, x - at - 1), w) ||
        !parseInt(std::string_view(body).substr(x + 1), h)) {
        throw Error("bad source '" + spec + "': expected yuyv:PATH@WIDTHxHEIGHT");
    }
    return openYuyvFile(body.substr(0, at), w, h, o.fps);
}

}  // namespace

std::unique_ptr<FrameSource> openSource(const std::string& spec, const SourceOptions& options) {
    if (spec == "demo:" || spec == "demo") {
        if (options.layout == nullptr) throw Error("demo: needs a layout to render");
        return openDemoSource(options);
    }
    if (spec.rfind("yuyv:", 0) == 0) return openYuyvSpec(spec, options);
    if (spec.rfind("v4l2:", 0) == 0 || spec.rfind("libcamera:", 0) == 0) {
        throw Error("source '" + spec + "': live cameras are not supported by this build yet");
    }
    if (spec.empty()) throw Error("empty source");
    return openOpenCvSource(spec, options.fps);
}

}  // namespace facebox
