// The libcamera backend's pure decisions (see libcamera_logic.hpp).
#include "hal/libcamera_logic.hpp"

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <ctime>
#include <limits>
#include <mutex>
#include <sstream>

namespace facebox {

namespace libcam {

namespace {

constexpr std::string_view kPrefix = "libcamera:";
constexpr std::string_view kReadable[] = {"YUYV", "NV12", "YUV420", "YUV422", "RGB888", "BGR888"};

bool iequals(std::string_view a, std::string_view b) {
    return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin(), [](char x, char y) {
               const auto lx = static_cast<char>(x >= 'A' && x <= 'Z' ? x - 'A' + 'a' : x);
               const auto ly = static_cast<char>(y >= 'A' && y <= 'Z' ? y - 'A' + 'a' : y);
               return lx == ly;
           });
}

std::string listIds(const std::vector<std::string>& ids) {
    std::string out;
    for (std::size_t i = 0; i < ids.size(); ++i) {
        out += (i == 0 ? "" : ", ") + std::to_string(i) + " = " + ids[i];
    }
    return out;
}

}  // namespace

std::string num(double v) {
    std::ostringstream s;
    s << v;
    return s.str();
}

std::optional<LibcameraSource> parseLibcameraSource(const std::string& spec, std::string& error) {
    const std::string usage =
        "bad source '" + spec + "': expected libcamera:N (a camera index) or libcamera:<camera id>";
    if (spec.rfind(kPrefix, 0) != 0) {
        error = usage;
        return std::nullopt;
    }
    const std::string rest = spec.substr(kPrefix.size());
    const bool bad_char = std::any_of(rest.begin(), rest.end(), [](char c) {
        return static_cast<unsigned char>(c) < 0x20 || c == 0x7f;
    });
    if (rest.empty() || bad_char || rest.front() == ' ' || rest.back() == ' ') {
        error = usage;
        return std::nullopt;
    }
    LibcameraSource source;
    if (std::all_of(rest.begin(), rest.end(), [](char c) { return c >= '0' && c <= '9'; })) {
        std::size_t index = 0;
        const auto [end, ec] = std::from_chars(rest.data(), rest.data() + rest.size(), index);
        if (ec != std::errc() || end != rest.data() + rest.size()) {
            error = usage;
            return std::nullopt;
        }
        source.index = index;
    } else {
        source.id = rest;
    }
    return source;
}

std::optional<std::size_t> findCamera(const LibcameraSource& source,
                                      const std::vector<std::string>& ids, const std::string& spec,
                                      std::string& error) {
    const std::string seen =
        ids.empty() ? "libcamera sees no camera (none connected, or its pipeline handler or IPA "
                      "module is missing)"
                    : "libcamera sees " + listIds(ids);
    if (source.index) {
        if (*source.index < ids.size()) return *source.index;
        error = spec + ": no camera " + std::to_string(*source.index) + "; " + seen;
        return std::nullopt;
    }
    const auto it = std::find(ids.begin(), ids.end(), source.id);
    if (it != ids.end()) return static_cast<std::size_t>(it - ids.begin());
    error = spec + ": no libcamera camera with id \"" + source.id + "\"; " + seen;
    return std::nullopt;
}

std::optional<PixelFormat> pixelFormatFromName(std::string_view name) {
    if (name == "YUYV") return PixelFormat::Yuyv;
    if (name == "NV12") return PixelFormat::Nv12;
    if (name == "YUV420") return PixelFormat::Yuv420p;
    if (name == "YUV422") return PixelFormat::Yuv422p;
    return std::nullopt;
}

bool isRgbFormat(std::string_view name) {
    return name == "RGB888" || name == "BGR888";
}

std::vector<std::string> preferredFormats(const std::vector<std::string>& offered) {
    std::vector<std::string> out;
    for (const std::string_view name : kReadable) {
        if (std::find(offered.begin(), offered.end(), name) != offered.end()) {
            out.emplace_back(name);
        }
    }
    return out;
}

PlaneLayout planeLayout(PixelFormat format, int width, int height, int stride) {
    (void)width;  // the stride carries it; kept for symmetry with frameBytes()
    PlaneLayout p;
    const int chroma_rows = (height + 1) / 2;
    int rows[3] = {height, 0, 0};
    p.stride[0] = stride;
    switch (format) {
        case PixelFormat::Yuyv:
            p.count = 1;
            break;
        case PixelFormat::Nv12:
            p.count = 2;
            p.stride[1] = stride;
            rows[1] = chroma_rows;
            break;
        case PixelFormat::Yuv420p:
        case PixelFormat::Yuv422p:
            p.count = 3;
            p.stride[1] = p.stride[2] = stride / 2;
            rows[1] = rows[2] = format == PixelFormat::Yuv420p ? chroma_rows : height;
            break;
    }
    std::size_t offset = 0;
    for (int i = 0; i < p.count; ++i) {
        p.offset[i] = offset;
        p.bytes[i] = static_cast<std::size_t>(p.stride[i]) * static_cast<std::size_t>(rows[i]);
        offset += p.bytes[i];
    }
    return p;
}

const ControlDesc* findControl(const std::vector<ControlDesc>& controls, std::string_view name) {
    for (const ControlDesc& c : controls) {
        if (iequals(c.name, name)) return &c;
    }
    return nullptr;
}

std::optional<std::string> checkControlValue(const ControlDesc& c, std::int64_t value) {
    const std::string v = c.name + " = " + std::to_string(value);
    if (c.array) {
        if (c.name == "FrameDurationLimits") return c.name + " is set from camera.fps";
        return c.name + " takes several values; [camera.controls] sets single numbers";
    }
    std::int64_t lo = std::numeric_limits<std::int64_t>::min();
    std::int64_t hi = std::numeric_limits<std::int64_t>::max();
    if (c.type == "bool") {
        lo = 0, hi = 1;
    } else if (c.type == "byte") {
        lo = 0, hi = 255;
    } else if (c.type == "int32") {
        lo = std::numeric_limits<std::int32_t>::min(),
        hi = std::numeric_limits<std::int32_t>::max();
    } else if (c.type != "int64" && c.type != "float") {
        return c.name + " is a " + c.type + " control; [camera.controls] sets numbers only";
    }
    if (value < lo || value > hi) {
        return v + ": a " + c.type + " takes " + std::to_string(lo) + ".." + std::to_string(hi);
    }
    const auto d = static_cast<double>(value);
    if (!c.values.empty()) {
        if (std::find(c.values.begin(), c.values.end(), d) != c.values.end()) return std::nullopt;
        std::string list;
        for (const double x : c.values) list += (list.empty() ? "" : ", ") + num(x);
        return v + " is not one of the values it takes: " + list;
    }
    // A pipeline handler may leave the range unset or inverted: then only the type limits.
    if (c.minimum && c.maximum && *c.minimum <= *c.maximum && (d < *c.minimum || d > *c.maximum)) {
        return v + " is out of range " + num(*c.minimum) + ".." + num(*c.maximum);
    }
    return std::nullopt;
}

std::string unknownControlMessage(std::string_view name, const std::vector<ControlDesc>& controls,
                                  const std::string& device, int line) {
    std::string out = "[camera.controls]";
    if (line > 0) out += " line " + std::to_string(line);
    out += ": libcamera camera " + device + " has no control \"" + std::string(name) + "\"; ";
    if (controls.empty()) return out + "it has no controls";
    out += "its controls are:";
    for (std::size_t i = 0; i < controls.size(); ++i) {
        out += (i == 0 ? " " : ", ") + controls[i].name;
    }
    return out;
}

std::int64_t frameDurationUs(double fps, std::int64_t min_us, std::int64_t max_us) {
    if (!(fps > 0.0)) return 0;
    std::int64_t d = std::llround(1e6 / fps);
    if (min_us > 0 && d < min_us) d = min_us;
    if (max_us > 0 && d > max_us) d = max_us;
    return d;
}

}  // namespace libcam

}  // namespace facebox
