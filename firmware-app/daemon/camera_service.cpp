// The camera service (see camera_service.hpp).
#include "firmware-app/daemon/camera_service.hpp"

#include <poll.h>
#include <pthread.h>
#include <spdlog/spdlog.h>
#include <sys/inotify.h>

#include <cerrno>
#include <cstring>
#include <string_view>

#include "hal/camera.hpp"
#include "hal/camera_source.hpp"
#include "hal/clock.hpp"
#include "hal/v4l2_logic.hpp"

namespace facebox {

CameraService::CameraService(const Config& config, CameraFactory factory,
                             CameraManagerOptions options, LatestMailbox<FrameRef>& frames)
    : config_(config), frames_(frames) {
    if (!factory) {
        const CameraConfig cam = config.camera;
        const Layout* layout = &config.layout;
        factory = [cam, layout] { return makeCamera(cam, layout); };
    }
    if (!options.on_timeout) {
        // A USB camera that keeps timing out (a wedged UVC firmware) gets a USB reset between
        // close and reopen, once a minute at most. Runs on the camera thread.
        options.on_timeout = [this](const CameraStatus& st) {
            if (!st.info.usb || !reset_policy_.onTimeout(monotonicNowNs())) return;
            std::string error;
            if (resetUsbDevice(*st.info.usb, error)) {
                spdlog::warn("camera: repeated frame timeouts, USB reset of {:04x}:{:04x}",
                             st.info.usb->vendor_id, st.info.usb->product_id);
            } else {
                spdlog::warn("camera: USB reset failed: {}", error);
            }
        };
    }
    manager_ = std::make_unique<CameraManager>(factory, options);
}

CameraService::~CameraService() {
    requestStop();
    join();
    if (closed_.valid()) closed_.wait();  // the closing thread uses the manager
}

void CameraService::start() {
    // USB hotplug: a camera plugged in is reopened at once instead of at the next 1 s retry.
    std::string error;
    const auto source = CameraSource::parse(config_.camera.source, error);
    if (source && source->kind == CameraSource::Kind::V4l2) {
        std::optional<std::pair<std::uint16_t, std::uint16_t>> filter;
        if (auto src = v4l2::parseV4l2Source(config_.camera.source, error); src && src->usb) {
            filter = std::make_pair(src->usb->vendor, src->usb->product);
        }
        std::string warning;
        hotplug_ = UsbHotplug::start(
            filter,
            [this](const UsbEvent& e) {
                if (!e.repeat) {
                    spdlog::info("usb: {:04x}:{:04x} {} (bus {} address {})", e.vendor_id,
                                 e.product_id, e.arrived ? "plugged in" : "removed", e.bus,
                                 e.address);
                }
                manager_->poke();
            },
            warning);
        {
            std::lock_guard lock(hotplug_mutex_);
            hotplug_text_ = hotplug_ ? "on" : "off: " + warning;
        }
        if (!hotplug_) spdlog::warn("usb hotplug: {}; reconnects wait for the 1 s retry", warning);
    }
    thread_ = std::thread([this] {
        pthread_setname_np(pthread_self(), "fb-camera");
        loop();
    });
}

void CameraService::requestStop() {
    stopping_ = true;
    stop_.signal();
}

void CameraService::join() {
    if (thread_.joinable()) thread_.join();
    hotplug_.reset();
}

bool CameraService::closeWithin(std::chrono::milliseconds deadline) {
    auto done = std::make_shared<std::promise<void>>();
    closed_ = done->get_future().share();
    std::thread([this, done] {
        manager_->camera().close();
        done->set_value();
    }).detach();
    return closed_.wait_for(deadline) == std::future_status::ready;
}

std::string CameraService::hotplugText() const {
    std::lock_guard lock(hotplug_mutex_);
    return hotplug_text_;
}

void CameraService::loop() {
    CameraManager& mgr = *manager_;
    FrameRef ref;
    CameraState last = mgr.state();
    std::string last_error;
    // A device node appearing in /dev (a camera plugged in, a driver bound again, USB or not)
    // retries at once instead of at the next 1 s tick: inotify on /dev, names video* / media*.
    // Without inotify the 1 s retry still finds it.
    const UniqueFd dev_watch(::inotify_init1(IN_NONBLOCK | IN_CLOEXEC));
    if (dev_watch && ::inotify_add_watch(dev_watch.get(), "/dev", IN_CREATE | IN_ATTRIB) < 0) {
        spdlog::debug("inotify on /dev: {}", std::strerror(errno));
    }
    alignas(inotify_event) char events[4096];
    while (!stopping_) {
        pollfd fds[4] = {{mgr.frameFd(), POLLIN, 0},
                         {mgr.wakeFd(), POLLIN, 0},
                         {stop_.fd(), POLLIN, 0},
                         {mgr.state() == CameraState::Streaming ? -1 : dev_watch.get(), POLLIN, 0}};
        const int timeout = std::min(mgr.timeoutMs(), 1000);
        const int rc = ::poll(fds, 4, timeout);
        if (stopping_) break;
        if (fds[3].fd >= 0 && (fds[3].revents & POLLIN) != 0) {
            bool camera_node = false;
            ssize_t n = 0;
            while ((n = ::read(dev_watch.get(), events, sizeof events)) > 0) {
                for (ssize_t off = 0; off < n;) {
                    const auto* e = reinterpret_cast<const inotify_event*>(events + off);
                    const std::string_view name = e->len > 0 ? e->name : "";
                    camera_node =
                        camera_node || name.starts_with("video") || name.starts_with("media");
                    off += static_cast<ssize_t>(sizeof(inotify_event) + e->len);
                }
            }
            // udev sets the node's group a moment after creating it (IN_ATTRIB): poke on both.
            if (camera_node) mgr.poke();
        }
        if (rc > 0 && fds[0].fd >= 0 && fds[0].revents != 0) {
            // Everything ready, but a bounded number of reads: a camera that has a new frame
            // again by the time one is read (slow conversion, an emulated CPU) must not keep
            // this loop from its tick() and from seeing stop().
            for (int reads = 0; reads < 8 && !stopping_; ++reads) {
                const ReadResult r = mgr.read(ref);
                if (r == ReadResult::Ok) {
                    reset_policy_.onFrames();
                    frames_.put(std::move(ref));  // latest wins
                } else if (r != ReadResult::BadFrame) {
                    break;
                }
            }
        }
        mgr.tick();
        if (mgr.state() != last) {
            const CameraStatus st = mgr.status();
            fps_.store(st.streaming ? st.info.fps : 0.0, std::memory_order_relaxed);
            if (st.streaming) {
                spdlog::info("camera: streaming {}", st.info.description);
            } else if (last == CameraState::Streaming || st.error_text != last_error) {
                spdlog::warn("camera: {} ({})", toString(st.state),
                             st.error_text.empty() ? "no error" : st.error_text);
            }
            if (!st.streaming) frames_.clear();  // a lost device's buffers go back at once
            last_error = st.error_text;
            last = st.state;
        }
    }
    frames_.clear();
    ref.reset();
}

}  // namespace facebox
