// The libcamera backend (see libcamera_camera.hpp): the pure decisions first, then the shared
// CameraManager, the stream a camera's FrameRefs keep alive, and the Camera itself.
//
// Threads: libcamera completes requests and reports removals on its own thread. Those
// callbacks only touch LibcameraStream under its mutex (push the request, write the eventfd);
// everything else runs on the camera thread. FrameRefs requeue from any thread, under the same
// mutex and only while the stream runs, so nothing is queued to a stopped camera (libcamera
// aborts on a request completing after stop()).
#include "hal/libcamera_camera.hpp"
#include "hal/clock.hpp"

#include "hal/frame_source.hpp"  // bgrToYuyv

#include <libcamera/libcamera.h>
#include <sys/eventfd.h>
#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <ctime>
#include <limits>
#include <mutex>
#include <sstream>

namespace lc = libcamera;

namespace facebox {

// ---- pure logic ----------------------------------------------------------------------------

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

std::string num(double v) {
    std::ostringstream s;
    s << v;
    return s.str();
}

}  // namespace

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

// ---- libcamera helpers ----------------------------------------------------------------------

namespace {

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

}  // namespace

// ---- the one CameraManager ------------------------------------------------------------------

namespace {

// libcamera allows one CameraManager per process: it is created on the first acquire and
// destroyed (stopped) when the last reference goes, under one mutex so that a new one is
// never made while the old one is still being torn down. Removals are dispatched to the
// streams that watch the removed camera under a second mutex, as they arrive on libcamera's
// thread, which the lifecycle mutex's holder may be joining.
struct Registry {
    std::mutex lifecycle;
    int refs = 0;
    std::unique_ptr<lc::CameraManager> manager;
    std::mutex watch_mutex;
    std::vector<std::pair<const lc::Camera*, LibcameraStream*>> watchers;
};

Registry& registry() {
    static auto* r = new Registry();  // never destroyed: outlives any camera at exit
    return *r;
}

void onCameraRemoved(std::shared_ptr<lc::Camera> camera);

}  // namespace

class LibcameraManagerRef {
  public:
    static std::unique_ptr<LibcameraManagerRef> acquire(std::string& error) {
        Registry& r = registry();
        std::lock_guard lock(r.lifecycle);
        if (r.refs == 0) {
            auto manager = std::make_unique<lc::CameraManager>();
            if (const int ret = manager->start(); ret < 0) {
                error = "libcamera: CameraManager::start: " + errText(ret);
                return nullptr;
            }
            manager->cameraRemoved.connect(&onCameraRemoved);
            r.manager = std::move(manager);
        }
        ++r.refs;
        return std::unique_ptr<LibcameraManagerRef>(new LibcameraManagerRef());
    }
    ~LibcameraManagerRef() {
        Registry& r = registry();
        std::lock_guard lock(r.lifecycle);
        if (--r.refs == 0) r.manager.reset();  // stops it and joins its thread
    }
    LibcameraManagerRef(const LibcameraManagerRef&) = delete;
    LibcameraManagerRef& operator=(const LibcameraManagerRef&) = delete;

    lc::CameraManager& get() { return *registry().manager; }
    void watch(const lc::Camera* camera, LibcameraStream* stream) {
        std::lock_guard lock(registry().watch_mutex);
        registry().watchers.emplace_back(camera, stream);
    }
    void unwatch(const LibcameraStream* stream) {
        std::lock_guard lock(registry().watch_mutex);
        auto& w = registry().watchers;
        w.erase(
            std::remove_if(w.begin(), w.end(), [&](const auto& e) { return e.second == stream; }),
            w.end());
    }

  private:
    LibcameraManagerRef() = default;
};

// ---- the stream: requests, mappings and the hand-off ---------------------------------------

// One configured stream's buffers: the requests, their memory mapped once, and the bridge
// from libcamera's thread (completions, removal) to the eventfd the daemon polls. FrameRefs
// hold it, so the mappings outlive close(); after close() their release is a no-op.
class LibcameraStream final : public FrameReleaser {
  public:
    explicit LibcameraStream(int event_fd) : event_fd_(event_fd) {}
    ~LibcameraStream() override {
        for (const auto& [address, length] : maps_) ::munmap(address, length);
    }
    LibcameraStream(const LibcameraStream&) = delete;
    LibcameraStream& operator=(const LibcameraStream&) = delete;

    // ---- set-up, camera thread, before streaming ----
    bool addBuffer(std::unique_ptr<lc::Request> request, const lc::FrameBuffer& buffer,
                   FrameView view, const libcam::PlaneLayout& layout, std::string& error);
    [[nodiscard]] lc::Request* request(std::uint32_t i) const { return requests_[i].get(); }
    [[nodiscard]] const FrameView& view(std::uint32_t i) const { return views_[i]; }
    [[nodiscard]] std::size_t size() const { return requests_.size(); }

    // ---- camera thread ----
    // Running: queues every request not on loan, with `controls`. 0 or a negative errno.
    int begin(lc::Camera* camera, const lc::ControlList& controls) {
        std::lock_guard lock(mutex_);
        camera_ = camera;
        for (std::uint32_t i = 0; i < requests_.size(); ++i) {
            if (state_[i] != Slot::Idle) continue;
            lc::Request* r = requests_[i].get();
            r->reuse(lc::Request::ReuseBuffers);
            for (const auto& [id, value] : controls) r->controls().set(id, value);
            if (const int ret = camera_->queueRequest(r); ret < 0) return ret;
            state_[i] = Slot::Queued;
        }
        return 0;
    }
    // No more requeues from here on: call before Camera::stop().
    void end() {
        std::lock_guard lock(mutex_);
        camera_ = nullptr;
        for (Slot& s : state_) {
            if (s == Slot::Queued) s = Slot::Idle;  // stop() cancels them
        }
        for (const std::uint32_t i : completed_) state_[i] = Slot::Idle;
        completed_.clear();
        drainLocked();
    }
    // close(): the fd is about to go and the requests with it.
    void detach() {
        std::lock_guard lock(mutex_);
        camera_ = nullptr;
        event_fd_ = -1;
        requests_.clear();
        state_.clear();
        completed_.clear();
    }
    // The completed requests, oldest first, into `out` (capacity reserved); true if lost.
    bool take(std::vector<std::uint32_t>& out) {
        std::lock_guard lock(mutex_);
        drainLocked();
        out.clear();
        out.insert(out.end(), completed_.begin(), completed_.end());
        completed_.clear();
        return lost_;
    }
    [[nodiscard]] bool lost() {
        std::lock_guard lock(mutex_);
        return lost_;
    }
    void requeue(std::uint32_t i) {
        std::lock_guard lock(mutex_);
        requeueLocked(i);
    }

    // ---- libcamera's thread ----
    void requestCompleted(lc::Request* request) {
        std::lock_guard lock(mutex_);
        const auto i = static_cast<std::uint32_t>(request->cookie());
        if (i >= state_.size()) return;
        if (camera_ == nullptr) {  // cancelled by stop()
            state_[i] = Slot::Idle;
            return;
        }
        state_[i] = Slot::Out;
        completed_.push_back(i);  // within the capacity reserved in addBuffer()
        signalLocked();
    }
    void markLost() {
        std::lock_guard lock(mutex_);
        lost_ = true;
        signalLocked();
    }

    // ---- any thread: a FrameRef died ----
    void releaseFrame(std::uint32_t slot) noexcept override {
        std::lock_guard lock(mutex_);
        if (slot < state_.size()) requeueLocked(slot);
    }

  private:
    enum class Slot : std::uint8_t { Idle, Queued, Out };

    void requeueLocked(std::uint32_t i) {
        if (camera_ == nullptr || lost_) {
            state_[i] = Slot::Idle;  // queued again at the next start()
            return;
        }
        lc::Request* r = requests_[i].get();
        r->reuse(lc::Request::ReuseBuffers);
        const int ret = camera_->queueRequest(r);
        state_[i] = ret == 0 ? Slot::Queued : Slot::Idle;
        if (ret == -ENODEV) {
            lost_ = true;
            signalLocked();
        }
    }
    void signalLocked() const {
        if (event_fd_ < 0) return;
        const std::uint64_t one = 1;
        [[maybe_unused]] const auto n = ::write(event_fd_, &one, sizeof one);
    }
    void drainLocked() const {
        if (event_fd_ < 0) return;
        std::uint64_t value = 0;
        [[maybe_unused]] const auto n = ::read(event_fd_, &value, sizeof value);
    }
    std::uint8_t* map(int fd, std::size_t length, std::string& error);

    std::mutex mutex_;
    lc::Camera* camera_ = nullptr;  // set while running only
    int event_fd_ = -1;
    bool lost_ = false;
    std::vector<std::unique_ptr<lc::Request>> requests_;  // index == cookie
    std::vector<Slot> state_;
    std::vector<std::uint32_t> completed_;
    std::vector<FrameView> views_;  // per request: planes and strides, filled per frame
    std::vector<std::pair<void*, std::size_t>> maps_;
};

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

namespace {

void onCameraRemoved(std::shared_ptr<lc::Camera> camera) {
    Registry& r = registry();
    std::lock_guard lock(r.watch_mutex);
    for (const auto& [watched, stream] : r.watchers) {
        if (watched == camera.get()) stream->markLost();
    }
}

}  // namespace

// ---- the camera -----------------------------------------------------------------------------

LibcameraSettings libcameraSettings(const CameraConfig& config) {
    LibcameraSettings s;
    s.source = config.source;
    s.width = config.width;
    s.height = config.height;
    s.fps = config.fps;
    s.controls = config.controls;
    s.controls_line = config.controls_line;
    return s;
}

LibcameraCamera::LibcameraCamera(LibcameraSettings settings) : settings_(std::move(settings)) {
    info_.backend = "libcamera";
    info_.device = settings_.source;
    info_.requested_fps = settings_.fps;
}

LibcameraCamera::~LibcameraCamera() {
    close();
}

CameraResult LibcameraCamera::open() {
    if (state_ != CameraState::Absent) return wrongState("open");
    CameraResult r = openSteps();
    if (!r) {
        close();  // releases whatever the steps got; the camera stays Absent
        error_ = r.error;
        return r;
    }
    state_ = CameraState::Opening;
    return r;
}

CameraResult LibcameraCamera::openSteps() {
    std::string error;
    const auto source = libcam::parseLibcameraSource(settings_.source, error);
    if (!source) return CameraResult::failure(CameraErrorKind::NoDevice, error);
    manager_ = LibcameraManagerRef::acquire(error);
    if (!manager_) return CameraResult::failure(CameraErrorKind::Io, error);
    const std::vector<std::shared_ptr<lc::Camera>> cameras = manager_->get().cameras();
    std::vector<std::string> ids;
    for (const auto& c : cameras) ids.push_back(c->id());
    const auto index = libcam::findCamera(*source, ids, settings_.source, error);
    if (!index) return CameraResult::failure(CameraErrorKind::NoDevice, error);
    camera_ = cameras[*index];
    info_.device = camera_->id();
    info_.card = cameraModel(*camera_);
    if (const int ret = camera_->acquire(); ret < 0) {
        const std::string why =
            ret == -EBUSY ? " is in use by another program" : ": " + errText(ret);
        return CameraResult::failure(errKind(ret), "libcamera camera " + info_.device + why);
    }
    acquired_ = true;
    if (auto r = configureStream(); !r) return r;
    if (auto r = allocateBuffers(); !r) return r;
    if (auto r = prepareControls(); !r) return r;
    info_.timestamps = "monotonic";
    info_.description = (info_.card.empty() ? std::string("camera") : info_.card) +
                        " (libcamera) " + info_.device + ", " + std::to_string(info_.width) + "x" +
                        std::to_string(info_.height) + " " + info_.pixel_format +
                        (converted_ ? " (converted to YUYV)" : "");
    return CameraResult::success();
}

CameraResult LibcameraCamera::configureStream() {
    const std::string& id = info_.device;
    for (const lc::StreamRole role : {lc::StreamRole::VideoRecording, lc::StreamRole::Viewfinder}) {
        config_ = camera_->generateConfiguration({role});
        if (config_ && !config_->empty()) break;
    }
    if (!config_ || config_->empty()) {
        return CameraResult::failure(CameraErrorKind::BadFormat,
                                     "libcamera camera " + id + " offers no video stream");
    }
    lc::StreamConfiguration& cfg = config_->at(0);
    const lc::StreamFormats formats = cfg.formats();  // a copy: validate() may touch cfg
    std::vector<std::string> offered;
    for (const lc::PixelFormat& pf : formats.pixelformats()) offered.push_back(pf.toString());
    const std::vector<std::string> candidates = libcam::preferredFormats(offered);
    if (candidates.empty()) {
        return CameraResult::failure(
            CameraErrorKind::BadFormat,
            "libcamera camera " + id +
                " offers no format facebox reads (YUYV, NV12, YUV420, YUV422, RGB888, BGR888), "
                "only " +
                join(offered));
    }
    const lc::Size want(static_cast<unsigned>(settings_.width),
                        static_cast<unsigned>(settings_.height));
    const unsigned int buffers =
        std::max(cfg.bufferCount, static_cast<unsigned int>(std::max(settings_.buffers, 1)));
    std::string tried;
    bool chosen = false;
    for (const std::string& name : candidates) {
        const lc::PixelFormat pf = lc::PixelFormat::fromString(name);
        cfg.pixelFormat = pf;
        cfg.size = want;
        cfg.bufferCount = buffers;
        const auto status = config_->validate();
        if (status != lc::CameraConfiguration::Invalid && cfg.pixelFormat == pf &&
            cfg.size == want) {
            chosen = true;
            break;
        }
        tried += (tried.empty() ? "" : "; ") + name + " " + want.toString() + " became " +
                 (status == lc::CameraConfiguration::Invalid
                      ? std::string("invalid")
                      : cfg.pixelFormat.toString() + " " + cfg.size.toString());
    }
    if (!chosen) {
        return CameraResult::failure(CameraErrorKind::BadFormat,
                                     "libcamera camera " + id + " cannot deliver " +
                                         want.toString() + " in a format facebox reads (" + tried +
                                         "); it offers " + join(describeFormats(formats)));
    }
    if (const int ret = camera_->configure(config_.get()); ret < 0) {
        return CameraResult::failure(errKind(ret),
                                     "libcamera camera " + id + ": configure: " + errText(ret));
    }
    info_.width = static_cast<int>(cfg.size.width);
    info_.height = static_cast<int>(cfg.size.height);
    info_.pixel_format = cfg.pixelFormat.toString();
    return CameraResult::success();
}

CameraResult LibcameraCamera::allocateBuffers() {
    const std::string& id = info_.device;
    const lc::StreamConfiguration& cfg = config_->at(0);
    lc::Stream* stream = cfg.stream();
    allocator_ = std::make_unique<lc::FrameBufferAllocator>(camera_);
    if (const int ret = allocator_->allocate(stream); ret <= 0) {
        return CameraResult::failure(errKind(ret),
                                     "libcamera camera " + id + ": buffer allocation: " +
                                         (ret == 0 ? std::string("no buffers") : errText(ret)));
    }
    event_fd_ = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
    if (event_fd_ < 0) {
        return CameraResult::failure(CameraErrorKind::Io,
                                     std::string("eventfd: ") + std::strerror(errno));
    }
    stream_ = std::make_shared<LibcameraStream>(event_fd_);
    const std::string name = cfg.pixelFormat.toString();
    const bool rgb = libcam::isRgbFormat(name);
    FrameView shape;
    shape.format = rgb ? PixelFormat::Yuyv : *libcam::pixelFormatFromName(name);
    shape.width = info_.width;
    shape.height = info_.height;
    // An RGB frame is one plane of stride x height: Yuyv's layout, whatever its bytes mean.
    const libcam::PlaneLayout layout =
        libcam::planeLayout(shape.format, shape.width, shape.height, static_cast<int>(cfg.stride));
    if (rgb) {
        if (info_.width % 2 != 0) {
            return CameraResult::failure(
                CameraErrorKind::BadFormat,
                "libcamera camera " + id + ": " + name + " needs an even width to become YUYV");
        }
        swap_rb_ = name == "BGR888";
        converted_ = std::make_shared<FrameSlots>(3);
        row_.resize(static_cast<std::size_t>(info_.width) * 3);
    }
    const auto& buffers = allocator_->buffers(stream);
    for (std::size_t i = 0; i < buffers.size(); ++i) {
        std::unique_ptr<lc::Request> request = camera_->createRequest(i);
        if (!request || request->addBuffer(stream, buffers[i].get()) < 0) {
            return CameraResult::failure(CameraErrorKind::Io,
                                         "libcamera camera " + id + ": cannot create a request");
        }
        std::string error;
        if (!stream_->addBuffer(std::move(request), *buffers[i], shape, layout, error)) {
            return CameraResult::failure(CameraErrorKind::BadFormat,
                                         "libcamera camera " + id + ": " + error);
        }
    }
    taken_.reserve(buffers.size());
    camera_->requestCompleted.connect(stream_.get(), &LibcameraStream::requestCompleted);
    manager_->watch(camera_.get(), stream_.get());
    return CameraResult::success();
}

CameraResult LibcameraCamera::prepareControls() {
    controls_ = std::make_unique<lc::ControlList>(lc::controls::controls);
    std::vector<std::pair<const lc::ControlId*, libcam::ControlDesc>> all;
    for (const auto& [id, info] : camera_->controls())
        all.emplace_back(id, describeControl(*id, info));
    std::sort(all.begin(), all.end(),
              [](const auto& a, const auto& b) { return a.second.name < b.second.name; });
    std::vector<libcam::ControlDesc> descs;
    info_.controls.clear();
    for (const auto& [id, d] : all) {
        descs.push_back(d);
        info_.controls.push_back(toCameraControl(d));
    }
    info_.applied.clear();
    const std::string where =
        "[camera.controls]" +
        (settings_.controls_line > 0 ? " line " + std::to_string(settings_.controls_line) : "") +
        ": libcamera camera " + info_.device + ": ";
    for (const auto& [name, value] : settings_.controls) {
        const libcam::ControlDesc* d = libcam::findControl(descs, name);
        if (d == nullptr) {
            return CameraResult::failure(
                CameraErrorKind::BadControl,
                libcam::unknownControlMessage(name, descs, info_.device, settings_.controls_line));
        }
        if (auto why = libcam::checkControlValue(*d, value)) {
            return CameraResult::failure(CameraErrorKind::BadControl, where + *why);
        }
        const lc::ControlId* id = all[static_cast<std::size_t>(d - descs.data())].first;
        controls_->set(id->id(), toControlValue(id->type(), value));
        info_.applied.emplace_back(d->name, value);
    }
    // The rate: FrameDurationLimits {d, d} where the camera has it. Otherwise the pipeline
    // runs at its own rate, known from the frames' FrameDuration or measured (0 until then).
    info_.fps = 0.0;
    limits_rate_ = false;
    const auto limits = camera_->controls().find(lc::controls::FrameDurationLimits.id());
    if (limits != camera_->controls().end()) {
        const auto lo = asDouble(limits->second.min()).value_or(0);
        const auto hi = asDouble(limits->second.max()).value_or(0);
        const std::int64_t d = libcam::frameDurationUs(settings_.fps, static_cast<std::int64_t>(lo),
                                                       static_cast<std::int64_t>(hi));
        if (d > 0) {
            controls_->set(lc::controls::FrameDurationLimits, {d, d});
            info_.fps = 1e6 / static_cast<double>(d);
            limits_rate_ = true;
        }
    }
    return CameraResult::success();
}

CameraResult LibcameraCamera::start() {
    if (state_ != CameraState::Opening) return wrongState("start");
    const std::string& id = info_.device;
    if (stream_->lost()) {
        return fail(CameraErrorKind::NoDevice, "libcamera camera " + id + " was removed");
    }
    if (const int ret = camera_->start(controls_.get()); ret < 0) {
        return fail(errKind(ret), "libcamera camera " + id + ": start: " + errText(ret));
    }
    started_ = true;
    last_sequence_.reset();
    rate_start_.reset();
    if (const int ret = stream_->begin(camera_.get(), *controls_); ret < 0) {
        stopStream();
        return fail(errKind(ret), "libcamera camera " + id + ": queueRequest: " + errText(ret));
    }
    state_ = CameraState::Streaming;
    return CameraResult::success();
}

void LibcameraCamera::stopStream() {
    if (!started_) return;
    stream_->end();   // first: nothing is requeued to a stopping camera
    camera_->stop();  // cancels what is queued, synchronously; a no-op once disconnected
    stream_->end();
    started_ = false;
}

void LibcameraCamera::stop() {
    if (state_ != CameraState::Streaming) return;
    stopStream();
    state_ = CameraState::Opening;
}

void LibcameraCamera::close() {
    stopStream();
    if (stream_) {
        if (camera_) camera_->requestCompleted.disconnect(stream_.get());
        if (manager_) manager_->unwatch(stream_.get());
        stream_->detach();  // drops the requests; FrameRefs still out keep the mappings
        stream_.reset();
    }
    allocator_.reset();  // frees the buffers (their memory lives on while mapped)
    config_.reset();
    controls_.reset();
    converted_.reset();  // FrameRefs still out keep their copies
    swap_rb_ = false;
    if (acquired_) camera_->release();
    acquired_ = false;
    camera_.reset();
    manager_.reset();  // the last user stops the CameraManager
    if (event_fd_ >= 0) ::close(event_fd_);
    event_fd_ = -1;
    state_ = CameraState::Absent;
}

int LibcameraCamera::fd() const {
    return state_ == CameraState::Streaming ? event_fd_ : -1;
}

ReadResult LibcameraCamera::lose(CameraErrorKind kind, std::string message) {
    state_ = CameraState::Lost;
    error_ = CameraError{kind, std::move(message)};
    return ReadResult::Lost;
}

ReadResult LibcameraCamera::read(FrameRef& out) {
    if (state_ == CameraState::Lost) return ReadResult::Lost;
    if (state_ != CameraState::Streaming) return ReadResult::WouldBlock;
    if (stream_->take(taken_)) {
        return lose(CameraErrorKind::NoDevice,
                    "libcamera camera " + info_.device + " was removed (unplugged?)");
    }
    if (taken_.empty()) return ReadResult::WouldBlock;
    // Oldest first: sequence gaps are frames the pipeline dropped; all but the newest
    // completed request go straight back (latest wins).
    bool bad = false;
    std::uint32_t index = 0;
    for (std::size_t k = 0; k < taken_.size(); ++k) {
        index = taken_[k];
        const lc::Request* request = stream_->request(index);
        const lc::FrameMetadata& md = request->buffers().begin()->second->metadata();
        bad = request->status() != lc::Request::RequestComplete ||
              md.status != lc::FrameMetadata::FrameSuccess;
        if (!bad) {
            if (last_sequence_ && md.sequence > *last_sequence_ + 1) {
                counters_.dropped += md.sequence - *last_sequence_ - 1;
            }
            last_sequence_ = md.sequence;
        }
        if (k + 1 == taken_.size()) break;
        ++(bad ? counters_.bad_frames : counters_.dropped);
        stream_->requeue(index);
    }
    lc::Request* request = stream_->request(index);
    const lc::FrameMetadata& md = request->buffers().begin()->second->metadata();
    std::size_t used = 0;
    for (const auto& p : md.planes()) used += p.bytesused;
    if (bad || used == 0) {
        // Read everything before the requeue: from then on libcamera owns the request.
        const std::string why =
            "frame " + std::to_string(md.sequence) +
            (bad ? (request->status() == lc::Request::RequestCancelled ? " cancelled"
                                                                       : " flagged as damaged")
                 : " is empty");
        stream_->requeue(index);
        ++counters_.bad_frames;
        error_ = CameraError{CameraErrorKind::BadFrame, why};
        return ReadResult::BadFrame;
    }
    FrameView view = stream_->view(index);
    view.sequence = md.sequence;
    view.timestamp_ns = md.timestamp != 0 ? static_cast<std::int64_t>(md.timestamp) : monotonicNowNs();
    noteRate(request->metadata().get(lc::controls::FrameDuration), view);
    if (converted_) return deliverConverted(index, view, out);
    out = FrameRef(view, stream_, index);
    ++counters_.frames;
    return ReadResult::Ok;
}

void LibcameraCamera::noteRate(std::optional<std::int64_t> frame_duration_us,
                               const FrameView& frame) {
    if (frame_duration_us && *frame_duration_us > 0) {
        info_.fps = 1e6 / static_cast<double>(*frame_duration_us);
        return;
    }
    if (!limits_rate_ || info_.fps == 0.0) {
        // No word from the pipeline: the sensor's rate over the stream so far, dropped frames
        // included (they have sequence numbers too).
        if (!rate_start_) {
            rate_start_ = std::pair{frame.timestamp_ns, frame.sequence};
        } else if (const std::int64_t dt = frame.timestamp_ns - rate_start_->first;
                   dt >= 500'000'000 && frame.sequence > rate_start_->second) {
            info_.fps = 1e9 * static_cast<double>(frame.sequence - rate_start_->second) /
                        static_cast<double>(dt);
        }
    }
}

ReadResult LibcameraCamera::deliverConverted(std::uint32_t index, const FrameView& rgb,
                                             FrameRef& out) {
    const int slot = converted_->acquire();
    if (slot < 0) {
        stream_->requeue(index);  // every converted frame is still held downstream
        ++counters_.dropped;
        return ReadResult::WouldBlock;
    }
    std::vector<std::uint8_t>& dst = converted_->storage(slot);
    const std::size_t bytes = frameBytes(PixelFormat::Yuyv, rgb.width, rgb.height);
    if (dst.size() != bytes) dst.resize(bytes);  // once per slot
    const auto row_bytes = static_cast<std::ptrdiff_t>(rgb.width) * 2;
    for (int y = 0; y < rgb.height; ++y) {
        const std::uint8_t* src = rgb.plane[0] + static_cast<std::ptrdiff_t>(y) * rgb.stride[0];
        if (swap_rb_) {
            for (std::size_t i = 0; i < row_.size(); i += 3) {
                row_[i] = src[i + 2], row_[i + 1] = src[i + 1], row_[i + 2] = src[i];
            }
            src = row_.data();
        }
        bgrToYuyv(src, rgb.width * 3, rgb.width, 1, dst.data() + y * row_bytes);
    }
    stream_->requeue(index);
    FrameView yuyv = rgb;
    yuyv.format = PixelFormat::Yuyv;
    yuyv.plane[0] = dst.data();
    yuyv.stride[0] = rgb.width * 2;
    out = converted_->makeRef(slot, yuyv);
    ++counters_.frames;
    return ReadResult::Ok;
}

// ---- facebox devices -------------------------------------------------------------------------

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
