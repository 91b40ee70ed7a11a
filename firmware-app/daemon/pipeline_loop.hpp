// The per-frame loop, one job: turn each camera frame into a published result. On its own
// thread ("fb-pipeline") it takes the newest frame from the mailbox, runs the Pipeline
// (tracker, smoother, solver), stamps the result's timecode (TimecodeClock::stamp: arithmetic
// on atomics), feeds the live CalibrationController, copies a frame for the preview tap when
// one is due, and pushes the result to the take recorder and every consumer queue (copies into preallocated slots: nothing allocated, nothing waited on). Commands
// (calibration steps, profile activations) are applied between frames; a finished calibration
// is made active at once and handed to `on_calibrated` (the control thread saves it: no file
// I/O here). It sends WATCHDOG=1 and keeps the status snapshot (latest result, frames, fps,
// calibration) that Daemon::status() reads.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "firmware-app/daemon/calibration_controller.hpp"
#include "firmware-app/daemon/channels.hpp"
#include "firmware-app/daemon/command_result.hpp"
#include "firmware-app/config/config.hpp"
#include "firmware-app/daemon/preview_tap.hpp"
#include "firmware-app/daemon/profile_board.hpp"
#include "firmware-app/daemon/take_recorder.hpp"
#include "firmware-app/daemon/timecode_clock.hpp"
#include "hal/camera.hpp"
#include "pipeline/pipeline.hpp"

namespace facebox {

struct PipelineSnapshot {
    std::uint64_t frames = 0;  // processed
    double fps = 0.0;          // processed frames per second, over the last ~second
    FrameResult latest;
    bool have_result = false;  // a result less than 2 s old
    std::int64_t latest_arrival_ns = 0;
    CalibrationStatus calibration;
};

struct Consumer {
    std::string name;
    std::shared_ptr<DropOldestQueue<FrameResult>> queue;
};

class PipelineLoop {
  public:
    struct Hooks {
        std::function<void(std::shared_ptr<const Profile>)> on_calibrated;  // to be saved
        std::function<void()> on_max_frames;                                 // stop the box
    };
    // `timecode` stamps every result (FrameResult::timecode) from its capture timestamp.
    PipelineLoop(const Config& config, LatestMailbox<FrameRef>& frames, TakeRecorder& takes,
                 PreviewTap& preview, ProfileBoard& profiles, const TimecodeClock& timecode,
                 Hooks hooks);
    ~PipelineLoop();
    PipelineLoop(const PipelineLoop&) = delete;
    PipelineLoop& operator=(const PipelineLoop&) = delete;

    // Before start(): the queues every result goes to.
    void addConsumer(Consumer consumer) { consumers_.push_back(std::move(consumer)); }
    [[nodiscard]] const std::vector<Consumer>& consumers() const { return consumers_; }

    // `watchdog`: send WATCHDOG=1 (systemd asked for it); `max_frames` < 0: no limit.
    void start(bool watchdog, std::int64_t max_frames);
    void requestStop();  // the mailbox must be closed too (the Daemon does both)
    void join();

    // Thread-safe; answered between frames by the pipeline thread.
    void calibrate(CalibrationAction action, CommandDone done);
    void activate(std::shared_ptr<const Profile> profile, std::string path, CommandDone done);

    [[nodiscard]] PipelineSnapshot snapshot() const;

  private:
    struct Command {
        enum class Kind { Calibrate, ActivateProfile } kind;
        CalibrationAction action = CalibrationAction::Rest;
        std::shared_ptr<const Profile> profile;
        std::string profile_path;
        CommandDone done;
    };
    void loop(bool watchdog, std::int64_t max_frames);
    void apply(Command& command, Pipeline& pipeline, CalibrationController& calibration);

    const Config& config_;
    LatestMailbox<FrameRef>& frames_;
    TakeRecorder& takes_;
    PreviewTap& preview_;
    ProfileBoard& profiles_;
    const TimecodeClock& timecode_;
    Hooks hooks_;
    std::vector<Consumer> consumers_;
    std::atomic<bool> stopping_{false};
    std::mutex command_mutex_;
    std::vector<Command> commands_;
    mutable std::mutex snapshot_mutex_;
    PipelineSnapshot snapshot_;
    std::thread thread_;
};

}  // namespace facebox
