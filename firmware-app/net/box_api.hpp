// What the network side needs of the box, and nothing more: the published status, the
// commands, the preview tap and a consumer queue. net/daemon_box.hpp implements it over the
// Daemon; the HTTP fuzz target (tests/fuzz) implements it with a box of its own, so the whole
// request path runs without a camera or a socket.
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "firmware-app/daemon/channels.hpp"
#include "firmware-app/daemon/command_result.hpp"
#include "firmware-app/daemon/daemon.hpp"

namespace facebox::net {

class BoxApi {
  public:
    virtual ~BoxApi() = default;

    [[nodiscard]] virtual DaemonStatus status() const = 0;
    // The camera's frame rate (Live Link's frame rate field), cheap enough for every frame.
    [[nodiscard]] virtual double cameraFps() const = 0;

    // Each calls `done` once, possibly on another thread (see Daemon).
    virtual void calibrate(CalibrationAction action, CommandDone done) = 0;
    virtual void startTake(const std::string& name, CommandDone done) = 0;
    // A take with a slate and number (Live Link Face's /RecordStart); /Slate and /Take.
    virtual void startTake(const TakeRequest& request, CommandDone done) = 0;
    virtual void setSlate(const std::string& slate) = 0;
    virtual void setTakeNumber(int take) = 0;
    // The timecode of this instant, as a frame captured now would be stamped (the clock or LTC).
    [[nodiscard]] virtual Timecode timecodeNow() const = 0;
    virtual void stopTake(CommandDone done) = 0;
    virtual void activateProfile(const std::string& name, CommandDone done) = 0;
    [[nodiscard]] virtual std::vector<ProfileEntry> profiles() const = 0;

    // The preview tap (Daemon::setPreviewWanted / takePreview).
    virtual void setPreviewWanted(bool wanted, double max_fps) = 0;
    virtual bool takePreview(std::vector<std::uint8_t>& bytes, FrameView& view,
                             FrameResult& result, std::chrono::milliseconds timeout) = 0;
    // Wakes a takePreview() that waits (stopping the preview thread).
    virtual void wakePreview() = 0;

    // A queue the pipeline pushes every result into (before the box runs).
    virtual std::shared_ptr<DropOldestQueue<FrameResult>> addConsumer(const std::string& name,
                                                                      std::size_t capacity) = 0;
};

}  // namespace facebox::net
