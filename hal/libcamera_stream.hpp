// Inside the libcamera backend (hal/libcamera_camera.cpp, libcamera_devices.cpp): the
// process's one CameraManager (reference counted) and the stream whose buffers FrameRefs keep
// alive, with the small conversions between libcamera's types and ours. Not for use outside
// hal/libcamera_*.cpp: it includes libcamera's headers.
//
// Threads: libcamera completes requests and reports removals on its own thread. Those
// callbacks only touch LibcameraStream under its mutex (push the request, signal the eventfd);
// everything else runs on the camera thread. FrameRefs requeue from any thread, under the same
// mutex and only while the stream runs, so nothing is queued to a stopped camera (libcamera
// aborts on a request completing after stop()).
#pragma once

#include <libcamera/libcamera.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "hal/camera.hpp"
#include "hal/libcamera_logic.hpp"

namespace facebox {

namespace lc = libcamera;

namespace libcam_detail {

std::string errText(int negative_errno);
CameraErrorKind errKind(int negative_errno);
const char* typeName(lc::ControlType type);
std::optional<double> asDouble(const lc::ControlValue& v);
bool isArrayControl(const lc::ControlId& id, const lc::ControlInfo& info);
libcam::ControlDesc describeControl(const lc::ControlId& id, const lc::ControlInfo& info);
CameraControl toCameraControl(const libcam::ControlDesc& d);
lc::ControlValue toControlValue(lc::ControlType type, std::int64_t v);
std::vector<std::string> describeFormats(const lc::StreamFormats& formats);
std::string join(const std::vector<std::string>& items);
std::string cameraModel(const lc::Camera& camera);

}  // namespace libcam_detail

class LibcameraStream;

namespace libcam_detail {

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

inline Registry& registry() {
    static auto* r = new Registry();  // never destroyed: outlives any camera at exit
    return *r;
}

void onCameraRemoved(std::shared_ptr<lc::Camera> camera);

}  // namespace libcam_detail

class LibcameraManagerRef {
  public:
    static std::unique_ptr<LibcameraManagerRef> acquire(std::string& error) {
        libcam_detail::Registry& r = libcam_detail::registry();
        std::lock_guard lock(r.lifecycle);
        if (r.refs == 0) {
            auto manager = std::make_unique<lc::CameraManager>();
            if (const int ret = manager->start(); ret < 0) {
                error = "libcamera: CameraManager::start: " + libcam_detail::errText(ret);
                return nullptr;
            }
            manager->cameraRemoved.connect(&libcam_detail::onCameraRemoved);
            r.manager = std::move(manager);
        }
        ++r.refs;
        return std::unique_ptr<LibcameraManagerRef>(new LibcameraManagerRef());
    }
    ~LibcameraManagerRef() {
        libcam_detail::Registry& r = libcam_detail::registry();
        std::lock_guard lock(r.lifecycle);
        if (--r.refs == 0) r.manager.reset();  // stops it and joins its thread
    }
    LibcameraManagerRef(const LibcameraManagerRef&) = delete;
    LibcameraManagerRef& operator=(const LibcameraManagerRef&) = delete;

    lc::CameraManager& get() { return *libcam_detail::registry().manager; }
    void watch(const lc::Camera* camera, LibcameraStream* stream) {
        std::lock_guard lock(libcam_detail::registry().watch_mutex);
        libcam_detail::registry().watchers.emplace_back(camera, stream);
    }
    void unwatch(const LibcameraStream* stream) {
        std::lock_guard lock(libcam_detail::registry().watch_mutex);
        auto& w = libcam_detail::registry().watchers;
        w.erase(
            std::remove_if(w.begin(), w.end(), [&](const auto& e) { return e.second == stream; }),
            w.end());
    }

  private:
    LibcameraManagerRef() = default;
};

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

}  // namespace facebox
