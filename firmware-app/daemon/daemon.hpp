// The capture daemon behind `facebox run` (SPEC section 2, 4, 6; docs/ARCHITECTURE.md): a few
// services with one job each, wired and owned here.
//
//   CameraService  (daemon/camera_service)  camera manager, /dev watch, USB hotplug and reset;
//                  thread "fb-camera" puts each frame into a LatestMailbox (latest wins)
//   PipelineLoop   (daemon/pipeline_loop)   tracker, smoother, solver, live calibration; thread
//                  "fb-pipeline" publishes every result to the consumers' DropOldestQueues
//   TakeRecorder   (daemon/take_recorder)   the take being recorded; thread "fb-takes"
//   ControlLoop    (daemon/control_loop)    signals, buttons + LED, sd_notify, profile saves;
//                  runs on the thread that calls run()
//   PreviewTap     (daemon/preview_tap)     frames copied for the status page's preview
//   Printer        (daemon/printer)         the weights on a terminal; thread "fb-print"
//   TimecodeClock  (daemon/timecode_clock)  capture time -> timecode; thread "fb-clock"
//                  samples the clock offsets and adjtimex once a second; with LTC, LtcInput
//                  (hal/ltc_input) decodes it on thread "fb-ltc"
//
// Nothing the pipeline thread does waits on a consumer: a stalled take disk or terminal fills
// its own queue, which then drops its oldest frames and counts them. Commands (calibration
// steps, takes, profiles) come from the buttons and from HTTP through the same thread-safe
// methods below, so they never disagree.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <future>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "firmware-app/daemon/box_state.hpp"
#include "firmware-app/daemon/calibration_controller.hpp"
#include "firmware-app/daemon/channels.hpp"
#include "firmware-app/daemon/command_result.hpp"
#include "firmware-app/config/config.hpp"
#include "firmware-app/daemon/take_recorder.hpp"
#include "firmware-app/daemon/timecode_clock.hpp"
#include "firmware-app/storage/profile_store.hpp"
#include "firmware-app/storage/takes.hpp"
#include "hal/button_logic.hpp"
#include "hal/buttons.hpp"
#include "hal/camera_manager.hpp"
#include "pipeline/pipeline.hpp"

namespace facebox {

class CameraService;
class PipelineLoop;
class ControlLoop;
class PreviewTap;
class Printer;
class ProfileBoard;
class LtcInput;

struct DaemonOptions {
    Config config;
    std::string config_origin = "built-in default";  // path, for logs and take sidecars
    std::string config_hash;                         // of the config text, for take sidecars

    // The profile to start with. Empty: the active profile in calibration.profile_dir.
    std::shared_ptr<const Profile> initial_profile;
    std::string initial_profile_origin;  // for the log: "--profile P.json", "demo"

    std::int64_t max_frames = -1;  // stop after this many processed frames (-1: run until stopped)
    std::optional<std::string> record_at_start;  // start a take with this name at once
    bool print = false;                          // weights on stdout
    int print_every = 1;

    // systemd: READY=1, WATCHDOG=1, STATUS=, STOPPING=1 (a no-op without NOTIFY_SOCKET).
    bool notify_systemd = true;
    // Block SIGTERM/SIGINT and take them through a signalfd in run(). Tests running the daemon
    // in-process turn this off and call stop().
    bool handle_signals = true;

    // Seams for tests; empty means the real thing.
    CameraFactory camera_factory;  // default: makeCamera(config.camera, &layout)
    CameraManagerOptions camera_options;
    // default: openGpioPanel(config.gpio) when the config has [gpio]; nullptr: no buttons.
    std::function<std::unique_ptr<ButtonPanel>(std::string& warning)> panel_factory;
    std::function<std::int64_t()> clock;  // CLOCK_MONOTONIC ns for buttons and LED
};

struct ConsumerStatus {
    std::string name;
    std::uint64_t pushed = 0;
    std::uint64_t dropped = 0;
};

// A consistent snapshot of the whole box for logs, the LED and the status page.
struct DaemonStatus {
    BoxState state = BoxState::NoCamera;
    LedState led = LedState::NoCamera;
    CameraStatus camera;
    std::uint64_t frames = 0;           // processed by the pipeline
    std::uint64_t frames_replaced = 0;  // camera frames the pipeline had no time for
    double fps = 0.0;                   // processed frames per second, over the last ~second
    FrameResult latest;                 // the newest result (markers, weights, residuals)
    bool have_result = false;
    std::int64_t latest_arrival_ns = 0;  // clock time the latest result was published
    CalibrationStatus calibration;
    std::string profile;  // active profile name, "" when uncalibrated
    std::string profile_path;
    std::vector<std::string> profile_warnings;
    std::string profile_error;  // last failure to load or save one
    TakeStatus take;
    std::string buttons;      // panel description, or why there is none
    std::string usb_hotplug;  // "on", "off: why", "" for cameras not on V4L2
    std::vector<ConsumerStatus> consumers;
    std::int64_t uptime_ns = 0;
    TimecodeStatus timecode;  // [timecode]: now, the clock's sync state, LTC
};

class Daemon {
  public:
    // Builds the camera (a malformed source throws facebox::Error: a start-up config error),
    // recovers takes a crash left open and loads the active profile. No thread runs yet.
    explicit Daemon(DaemonOptions options);
    ~Daemon();
    Daemon(const Daemon&) = delete;
    Daemon& operator=(const Daemon&) = delete;

    // Starts the threads and runs the control loop on the calling thread until stop(), a
    // signal or max_frames; then stops every thread, closing a take. Returns an exit code.
    int run();
    // Thread-safe; run() returns within a second or two.
    void stop();
    // After run(): the camera did not close within 1.5 s (a driver stuck in its stop). The
    // data is safe (takes closed, profiles saved); the caller should exit the process without
    // destroying the Daemon (whose destructor would wait for the close).
    [[nodiscard]] bool shutdownStuck() const { return shutdown_stuck_; }

    // Commands, thread-safe. `done` is called once with the result, by the thread that owns
    // the work: the pipeline thread between frames for calibration (it never waits on anyone),
    // the take thread once a take's files exist (or could not be made), the control thread for
    // profiles. The future forms are for tests and the command line.
    void calibrate(CalibrationAction action, CommandDone done);
    // Starts a take (the name may be empty), or stops the current one.
    void startTake(const std::string& name, CommandDone done);
    void startTake(const TakeRequest& request, CommandDone done);
    void setSlate(const std::string& slate);
    void setTakeNumber(int take);
    [[nodiscard]] Timecode timecodeNow() const;
    // [box] name, or the host name: the takes' subject, the Live Link subject, the mDNS name.
    [[nodiscard]] const std::string& boxName() const { return box_name_; }
    void stopTake(CommandDone done);
    // Activates a saved profile by name.
    void activateProfile(const std::string& name, CommandDone done);
    std::future<CommandResult> calibrate(CalibrationAction action);
    std::future<CommandResult> startTake(const std::string& name);
    std::future<CommandResult> stopTake();
    std::future<CommandResult> activateProfile(const std::string& name);
    [[nodiscard]] std::vector<ProfileEntry> profiles() const;

    [[nodiscard]] DaemonStatus status() const;
    [[nodiscard]] const Config& config() const { return options_.config; }
    [[nodiscard]] CameraManager& cameraManager();
    // The frame rate the camera streams at (0 when it does not), cheap enough for every frame.
    [[nodiscard]] double cameraFps() const;

    // Preview tap for the status page (daemon/preview_tap.hpp).
    void setPreviewWanted(bool wanted, double max_fps);
    // Swaps the newest copied frame into `bytes` (`view` points into it) with its result;
    // waits up to `timeout` for one; false if nothing new came.
    bool takePreview(std::vector<std::uint8_t>& bytes, FrameView& view, FrameResult& result,
                     std::chrono::milliseconds timeout = std::chrono::milliseconds(0));
    // Ends a takePreview() that is waiting (false), so its thread can stop.
    void wakePreview();

    // For consumers (the network loop): a queue the pipeline thread pushes every result into.
    // Call before run().
    std::shared_ptr<DropOldestQueue<FrameResult>> addConsumer(const std::string& name,
                                                              std::size_t capacity);

  private:
    std::int64_t now() const;

    DaemonOptions options_;
    mutable ProfileStore store_;
    std::int64_t start_ns_ = 0;
    std::atomic<bool> stopping_{false};
    bool shutdown_stuck_ = false;

    LatestMailbox<FrameRef> frames_;
    std::unique_ptr<ProfileBoard> profiles_;
    std::unique_ptr<TimecodeClock> timecode_;
    std::unique_ptr<LtcInput> ltc_;  // [timecode] source = "ltc" only
    std::unique_ptr<PreviewTap> preview_;
    std::unique_ptr<CameraService> camera_;
    std::unique_ptr<TakeRecorder> takes_;
    std::string box_name_;  // [box] name, or the host name (the takes' subject)
    std::unique_ptr<PipelineLoop> pipeline_;
    std::unique_ptr<ControlLoop> control_;
    std::unique_ptr<Printer> printer_;
};

// FNV-1a 64 of a text, as 16 hex digits (the config hash in take sidecars).
std::string textHash(const std::string& text);

}  // namespace facebox
