// The pipeline loop (see pipeline_loop.hpp).
#include "firmware-app/daemon/pipeline_loop.hpp"

#include <pthread.h>
#include <spdlog/spdlog.h>
#include <systemd/sd-daemon.h>

#include "firmware-app/storage/profile_store.hpp"
#include "hal/clock.hpp"
#include "hal/lens.hpp"

namespace facebox {
namespace {

constexpr auto kIdleWait = std::chrono::milliseconds(200);

const char* actionName(CalibrationAction a) {
    switch (a) {
        case CalibrationAction::Rest: return "rest";
        case CalibrationAction::Pose: return "pose";
        case CalibrationAction::Back: return "back";
        case CalibrationAction::Reset: return "reset";
    }
    return "?";
}

}  // namespace

PipelineLoop::PipelineLoop(const Config& config, LatestMailbox<FrameRef>& frames,
                           TakeRecorder& takes, PreviewTap& preview, ProfileBoard& profiles,
                           const TimecodeClock& timecode, Hooks hooks)
    : config_(config),
      frames_(frames),
      takes_(takes),
      preview_(preview),
      profiles_(profiles),
      timecode_(timecode),
      hooks_(std::move(hooks)) {
    snapshot_.latest = makeFrameResult(config.layout);
}

PipelineLoop::~PipelineLoop() {
    requestStop();
    join();
}

void PipelineLoop::start(bool watchdog, std::int64_t max_frames) {
    thread_ = std::thread([this, watchdog, max_frames] {
        pthread_setname_np(pthread_self(), "fb-pipeline");
        loop(watchdog, max_frames);
    });
}

void PipelineLoop::requestStop() { stopping_ = true; }

void PipelineLoop::join() {
    if (thread_.joinable()) thread_.join();
}

void PipelineLoop::calibrate(CalibrationAction action, CommandDone done) {
    Command c{Command::Kind::Calibrate};
    c.action = action;
    c.done = std::move(done);
    std::lock_guard lock(command_mutex_);
    commands_.push_back(std::move(c));
}

void PipelineLoop::activate(std::shared_ptr<const Profile> profile, std::string path,
                            CommandDone done) {
    Command c{Command::Kind::ActivateProfile};
    c.profile = std::move(profile);
    c.profile_path = std::move(path);
    c.done = std::move(done);
    std::lock_guard lock(command_mutex_);
    commands_.push_back(std::move(c));
}

PipelineSnapshot PipelineLoop::snapshot() const {
    std::lock_guard lock(snapshot_mutex_);
    return snapshot_;
}

void PipelineLoop::apply(Command& command, Pipeline& pipeline, CalibrationController& calibration) {
    switch (command.kind) {
        case Command::Kind::Calibrate: {
            const CommandResult r = calibration.apply(command.action);
            if (r.ok()) {
                spdlog::info("calibration: {}", actionName(command.action));
            } else {
                spdlog::warn("calibration: {} refused: {}", actionName(command.action), r.message);
            }
            command.done(r);
            break;
        }
        case Command::Kind::ActivateProfile:
            pipeline.setProfile(command.profile, true);
            profiles_.setActive(command.profile, command.profile_path);
            command.done(CommandResult::done());
            break;
    }
}

void PipelineLoop::loop(bool watchdog, std::int64_t max_frames) {
    const Config& config = config_;
    const auto lens = makeLens(config.camera);  // [camera.lens], or none
    Pipeline pipeline(config.layout, config.pipeline, lens.get());
    pipeline.setProfile(profiles_.profile(), true);
    CalibrationController calibration(config.layout, config.calibration.capture_frames);
    FrameResult result = pipeline.makeResult();
    FrameRef ref;
    std::vector<Command> commands;
    commands.reserve(16);

    // WATCHDOG=1 from this loop: a pipeline stuck in a frame stops the pings and systemd
    // restarts the service. It wakes at least every 200 ms, with or without frames.
    std::uint64_t watchdog_us = 0;
    watchdog = watchdog && sd_watchdog_enabled(0, &watchdog_us) > 0;
    const std::int64_t watchdog_every_ns = static_cast<std::int64_t>(watchdog_us) * 1000 / 3;
    std::int64_t next_ping_ns = 0;

    std::uint64_t frames = 0;
    std::uint64_t calibration_revision = ~0ULL;
    std::int64_t fps_window_start = 0;
    std::uint64_t fps_window_frames = 0;
    double fps = 0.0;

    while (!stopping_) {
        const bool got = frames_.take(ref, kIdleWait);
        {
            std::lock_guard lock(command_mutex_);
            commands.swap(commands_);
        }
        for (Command& c : commands) apply(c, pipeline, calibration);
        commands.clear();

        const std::int64_t t = monotonicNowNs();
        if (watchdog && t >= next_ping_ns) {
            sd_notify(0, "WATCHDOG=1");
            next_ping_ns = t + watchdog_every_ns;
        }
        if (t - fps_window_start >= 1'000'000'000) {
            fps = fps_window_start == 0 ? 0.0
                                        : static_cast<double>(fps_window_frames) * 1e9 /
                                              static_cast<double>(t - fps_window_start);
            fps_window_start = t;
            fps_window_frames = 0;
        }

        if (got) {
            pipeline.process(ref.view(), result);
            result.timecode = timecode_.stamp(result.timestamp_ns);
            if (preview_.due(t)) preview_.offer(ref.view(), result, t);
            const bool in_take = takes_.captureFrame(ref.view(), result);
            ref.reset();  // the buffer goes back to the camera before anything else
            calibration.onFrame(result);
            if (std::optional<Profile> finished = calibration.takeProfile()) {
                // Active at once; saved by the control thread (file I/O stays off this one).
                finished->name = ProfileStore::timeName();
                finished->lens = lensFingerprint(config_.camera.lens);
                auto p = std::make_shared<const Profile>(std::move(*finished));
                pipeline.setProfile(p, false);
                profiles_.setActive(p, "");
                if (hooks_.on_calibrated) hooks_.on_calibrated(p);
            }
            ++frames;
            ++fps_window_frames;
            takes_.push(result, in_take);
            for (const Consumer& c : consumers_) c.queue->push(result);
        }

        const bool calibration_changed = calibration.revision() != calibration_revision;
        CalibrationStatus calibration_status;
        if (calibration_changed) {
            calibration_status = calibration.status();  // allocates: only when it changed
            calibration_revision = calibration.revision();
        }
        {
            std::lock_guard lock(snapshot_mutex_);
            if (got) {
                snapshot_.latest = result;  // same sizes: copy-assignment reuses the capacity
                snapshot_.have_result = true;
                snapshot_.latest_arrival_ns = t;
            }
            snapshot_.frames = frames;
            snapshot_.fps = fps;
            if (calibration_changed) snapshot_.calibration = std::move(calibration_status);
            snapshot_.calibration.captured_frames = calibration.capturedFrames();
            if (!got) {
                snapshot_.have_result =
                    snapshot_.have_result && t - snapshot_.latest_arrival_ns < 2'000'000'000;
            }
        }
        if (max_frames >= 0 && frames >= static_cast<std::uint64_t>(max_frames) &&
            hooks_.on_max_frames) {
            hooks_.on_max_frames();  // the control loop wakes up and shuts everything down
        }
    }
    // Commands that arrived too late still get an answer.
    std::lock_guard lock(command_mutex_);
    for (Command& c : commands_) {
        c.done(CommandResult::failed(CommandError::Unavailable, "the daemon is stopping"));
    }
    commands_.clear();
}

}  // namespace facebox
