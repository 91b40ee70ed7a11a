// BoxApi over the real Daemon: every call forwards to the Daemon's thread-safe methods.
#pragma once

#include "firmware-app/net/box_api.hpp"

namespace facebox::net {

class DaemonBox final : public BoxApi {
  public:
    explicit DaemonBox(Daemon& daemon) : daemon_(daemon) {}

    [[nodiscard]] DaemonStatus status() const override { return daemon_.status(); }
    [[nodiscard]] double cameraFps() const override { return daemon_.cameraFps(); }
    void calibrate(CalibrationAction action, CommandDone done) override {
        daemon_.calibrate(action, std::move(done));
    }
    void startTake(const std::string& name, CommandDone done) override {
        daemon_.startTake(name, std::move(done));
    }
    void startTake(const TakeRequest& request, CommandDone done) override {
        daemon_.startTake(request, std::move(done));
    }
    void setSlate(const std::string& slate) override { daemon_.setSlate(slate); }
    void setTakeNumber(int take) override { daemon_.setTakeNumber(take); }
    [[nodiscard]] Timecode timecodeNow() const override { return daemon_.timecodeNow(); }
    void stopTake(CommandDone done) override { daemon_.stopTake(std::move(done)); }
    void activateProfile(const std::string& name, CommandDone done) override {
        daemon_.activateProfile(name, std::move(done));
    }
    [[nodiscard]] std::vector<ProfileEntry> profiles() const override { return daemon_.profiles(); }
    void setPreviewWanted(bool wanted, double max_fps) override {
        daemon_.setPreviewWanted(wanted, max_fps);
    }
    bool takePreview(std::vector<std::uint8_t>& bytes, FrameView& view, FrameResult& result,
                     std::chrono::milliseconds timeout) override {
        return daemon_.takePreview(bytes, view, result, timeout);
    }
    void wakePreview() override { daemon_.wakePreview(); }
    std::shared_ptr<DropOldestQueue<FrameResult>> addConsumer(const std::string& name,
                                                              std::size_t capacity) override {
        return daemon_.addConsumer(name, capacity);
    }

  private:
    Daemon& daemon_;
};

}  // namespace facebox::net
