// The preview thread (see preview_service.hpp).
#include "firmware-app/net/preview_service.hpp"

#include <pthread.h>

#include <algorithm>
#include <chrono>

#include "firmware-app/net/preview.hpp"
#include "hal/clock.hpp"

namespace facebox::net {

using namespace std::chrono_literals;

PreviewService::PreviewService(BoxApi& box, const Config& config, std::function<void(Jpeg)> on_jpeg)
    : box_(box), config_(config), on_jpeg_(std::move(on_jpeg)) {}

PreviewService::~PreviewService() { stop(); }

void PreviewService::start() {
    {
        std::lock_guard lock(mutex_);
        if (running_) return;
        running_ = true;
    }
    thread_ = std::thread([this] {
        pthread_setname_np(pthread_self(), "fb-preview");
        run();
    });
}

void PreviewService::stop() {
    {
        std::lock_guard lock(mutex_);
        if (!running_) return;
        running_ = false;
    }
    wake_.notify_all();
    box_.wakePreview();
    if (thread_.joinable()) thread_.join();
}

void PreviewService::setViewers(int viewers) {
    {
        std::lock_guard lock(mutex_);
        viewers_ = viewers;
    }
    wake_.notify_all();
}

void PreviewService::wantSnapshot() {
    {
        std::lock_guard lock(mutex_);
        snapshot_until_ns_ = monotonicNowNs() + 2'000'000'000;
    }
    wake_.notify_all();
}

std::uint64_t PreviewService::frames() const {
    std::lock_guard lock(mutex_);
    return frames_;
}

void PreviewService::run() {
    PreviewRenderer renderer(config_.layout, std::max(64, config_.http.preview_width));
    std::vector<std::uint8_t> bytes;
    FrameView view;
    FrameResult result = makeFrameResult(config_.layout);
    const int fps = std::clamp(config_.http.preview_fps, 1, 60);
    bool wanted = false;
    std::int64_t last_card_ns = 0;
    for (;;) {
        {
            std::unique_lock lock(mutex_);
            // Asleep until someone wants a picture (or the service stops).
            auto want = [&] { return viewers_ > 0 || monotonicNowNs() < snapshot_until_ns_; };
            if (!want() && running_) {
                if (wanted) {
                    box_.setPreviewWanted(false, fps);
                    wanted = false;
                }
                wake_.wait(lock, [&] { return want() || !running_; });
            }
            if (!running_) break;
        }
        if (!wanted) {
            box_.setPreviewWanted(true, fps);
            wanted = true;
        }
        // The next frame the daemon copies for us, or the card when there is none.
        const bool got = box_.takePreview(bytes, view, result, 500ms);
        const DaemonStatus s = box_.status();
        PreviewOverlay overlay;
        overlay.state = std::string(boxStateName(s.state));
        overlay.fps = s.fps;
        overlay.recording = s.take.recording;
        if (s.calibration.active) {
            overlay.calibration = "step " + std::to_string(s.calibration.step + 1) + "/" +
                                  std::to_string(s.calibration.steps) + ": " +
                                  (s.calibration.group.empty() ? "rest" : s.calibration.group) +
                                  (s.calibration.capturing ? " - capturing, hold still"
                                   : s.calibration.step == 0 ? " - relax, press REST"
                                                             : " - make the pose, press POSE");
        }
        auto out = std::make_shared<std::vector<std::uint8_t>>();
        const std::int64_t now = monotonicNowNs();
        if (got && s.camera.streaming) {
            renderer.render(view, result, overlay, *out);
        } else if (!s.camera.streaming && now - last_card_ns >= 450'000'000) {
            renderer.renderNoCamera(overlay, *out);  // twice a second is plenty
            last_card_ns = now;
        }
        if (out->empty()) continue;  // nothing new, or the encoder failed: keep the last one
        {
            std::lock_guard lock(mutex_);
            ++frames_;
        }
        on_jpeg_(std::move(out));
    }
    if (wanted) box_.setPreviewWanted(false, fps);
}

}  // namespace facebox::net
