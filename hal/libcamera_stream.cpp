// The libcamera manager, stream and type conversions (see libcamera_stream.hpp).
#include "hal/libcamera_stream.hpp"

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
namespace libcam_detail {

std::string errText(int negative_errno) {
    return std::strerror(-negative_errno);
}

CameraErrorKind errKind(int negative_errno) {
    if (negative_errno == -ENODEV) return CameraErrorKind::NoDevice;
    if (negative_errno == -EBUSY) return CameraErrorKind::Busy;
    return CameraErrorKind::Io;
}

const char* typeName(lc::ControlType type) {
    switch (type) {
        case lc::ControlTypeNone:
            return "none";
        case lc::ControlTypeBool:
            return "bool";
        case lc::ControlTypeByte:
            return "byte";
        case lc::ControlTypeInteger32:
            return "int32";
        case lc::ControlTypeInteger64:
            return "int64";
        case lc::ControlTypeFloat:
            return "float";
        case lc::ControlTypeString:
            return "string";
        case lc::ControlTypeRectangle:
            return "rectangle";
        case lc::ControlTypeSize:
            return "size";
    }
    return "?";
}

std::optional<double> asDouble(const lc::ControlValue& v) {
    if (v.isNone() || v.isArray()) return std::nullopt;
    switch (v.type()) {
        case lc::ControlTypeBool:
            return v.get<bool>() ? 1.0 : 0.0;
        case lc::ControlTypeByte:
            return v.get<std::uint8_t>();
        case lc::ControlTypeInteger32:
            return v.get<std::int32_t>();
        case lc::ControlTypeInteger64:
            return static_cast<double>(v.get<std::int64_t>());
        case lc::ControlTypeFloat:
            return v.get<float>();
        default:
            return std::nullopt;
    }
}

// The array controls of libcamera 0.0.x: their ControlId does not say so, their ControlInfo
// often does not either, and a scalar where a span is read would be read out of bounds.
bool isArrayControl(const lc::ControlId& id, const lc::ControlInfo& info) {
    const unsigned int n = id.id();
    return info.min().isArray() || n == lc::controls::ColourGains.id() ||
           n == lc::controls::SensorBlackLevels.id() ||
           n == lc::controls::ColourCorrectionMatrix.id() ||
           n == lc::controls::FrameDurationLimits.id();
}

libcam::ControlDesc describeControl(const lc::ControlId& id, const lc::ControlInfo& info) {
    libcam::ControlDesc d;
    d.name = id.name();
    d.type = typeName(id.type());
    d.array = isArrayControl(id, info);
    d.minimum = asDouble(info.min());
    d.maximum = asDouble(info.max());
    d.default_value = asDouble(info.def());
    for (const lc::ControlValue& v : info.values()) {
        if (auto x = asDouble(v)) d.values.push_back(*x);
    }
    return d;
}

CameraControl toCameraControl(const libcam::ControlDesc& d) {
    CameraControl c;
    c.name = d.name;
    c.label = d.name;
    c.type = d.array ? d.type + "[]" : d.type;
    c.minimum = static_cast<std::int64_t>(d.minimum.value_or(0));
    c.maximum = static_cast<std::int64_t>(d.maximum.value_or(0));
    c.default_value = static_cast<std::int64_t>(d.default_value.value_or(0));
    for (const double v : d.values) c.menu.push_back(libcam::num(v));
    return c;
}

lc::ControlValue toControlValue(lc::ControlType type, std::int64_t v) {
    switch (type) {
        case lc::ControlTypeBool:
            return lc::ControlValue(v != 0);
        case lc::ControlTypeByte:
            return lc::ControlValue(static_cast<std::uint8_t>(v));
        case lc::ControlTypeInteger32:
            return lc::ControlValue(static_cast<std::int32_t>(v));
        case lc::ControlTypeInteger64:
            return lc::ControlValue(v);
        case lc::ControlTypeFloat:
            return lc::ControlValue(static_cast<float>(v));
        default:
            return {};
    }
}

// "YUYV 640x480" per size (or one "YUYV 16x16..1920x1080" for a range without a list).
std::vector<std::string> describeFormats(const lc::StreamFormats& formats) {
    std::vector<std::string> out;
    for (const lc::PixelFormat& pf : formats.pixelformats()) {
        const std::vector<lc::Size> sizes = formats.sizes(pf);
        if (sizes.empty()) {
            const lc::SizeRange r = formats.range(pf);
            out.push_back(pf.toString() + " " + r.min.toString() + ".." + r.max.toString());
        }
        for (const lc::Size& s : sizes) out.push_back(pf.toString() + " " + s.toString());
    }
    return out;
}

std::string join(const std::vector<std::string>& items) {
    std::string out;
    for (const std::string& s : items) out += (out.empty() ? "" : ", ") + s;
    return out.empty() ? "nothing" : out;
}

std::string cameraModel(const lc::Camera& camera) {
    return camera.properties().get(lc::properties::Model).value_or("");
}


}  // namespace libcam_detail

std::uint8_t* LibcameraStream::map(int fd, std::size_t length, std::string& error) {
    void* p = ::mmap(nullptr, length, PROT_READ, MAP_SHARED, fd, 0);
    if (p == MAP_FAILED) {
        error = "mmap of a " + std::to_string(length) + "-byte buffer: " + std::strerror(errno);
        return nullptr;
    }
    maps_.emplace_back(p, length);
    return static_cast<std::uint8_t*>(p);
}

bool LibcameraStream::addBuffer(std::unique_ptr<lc::Request> request, const lc::FrameBuffer& buffer,
                                FrameView view, const libcam::PlaneLayout& layout,
                                std::string& error) {
    const auto& planes = buffer.planes();
    const bool split = planes.size() >= static_cast<std::size_t>(layout.count);
    if (planes.empty() || (!split && planes.size() != 1)) {
        error = "a buffer of " + std::to_string(planes.size()) + " planes for a format of " +
                std::to_string(layout.count);
        return false;
    }
    // Planes sharing a dmabuf are mapped once, over the extent they use.
    std::vector<std::pair<int, std::uint8_t*>> bases;
    auto offsetOf = [](const lc::FrameBuffer::Plane& p) -> std::size_t {
        return p.offset == lc::FrameBuffer::Plane::kInvalidOffset ? 0 : p.offset;
    };
    for (const auto& plane : planes) {
        const int fd = plane.fd.get();
        if (std::any_of(bases.begin(), bases.end(), [&](const auto& b) { return b.first == fd; })) {
            continue;
        }
        std::size_t extent = 0;
        for (const auto& other : planes) {
            if (other.fd.get() == fd) extent = std::max(extent, offsetOf(other) + other.length);
        }
        std::uint8_t* base = map(fd, extent, error);
        if (base == nullptr) return false;
        bases.emplace_back(fd, base);
    }
    auto baseOf = [&](int fd) {
        return std::find_if(bases.begin(), bases.end(),
                            [&](const auto& b) { return b.first == fd; })
            ->second;
    };
    for (int k = 0; k < layout.count; ++k) {
        const auto& plane = planes[split ? k : 0];
        const std::size_t within = split ? 0 : layout.offset[k];
        if (within + layout.bytes[k] > plane.length) {
            error = "plane " + std::to_string(k) + " holds " + std::to_string(plane.length) +
                    " bytes, the frame needs " + std::to_string(within + layout.bytes[k]);
            return false;
        }
        view.plane[k] = baseOf(plane.fd.get()) + offsetOf(plane) + within;
        view.stride[k] = layout.stride[k];
    }
    std::lock_guard lock(mutex_);
    requests_.push_back(std::move(request));
    state_.push_back(Slot::Idle);
    views_.push_back(view);
    completed_.reserve(requests_.size());
    return true;
}

namespace libcam_detail {

void onCameraRemoved(std::shared_ptr<lc::Camera> camera) {
    Registry& r = registry();
    std::lock_guard lock(r.watch_mutex);
    for (const auto& [watched, stream] : r.watchers) {
        if (watched == camera.get()) stream->markLost();
    }
}

}  // namespace

}  // namespace facebox
