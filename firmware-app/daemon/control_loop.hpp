// The box's control loop, one job: the things a person or systemd does to the box. It runs on
// the thread that called Daemon::run() and owns the signalfd (SIGTERM, SIGINT: blocked in every
// thread before any starts), the button panel and its LED, sd_notify READY / STATUS / STOPPING,
// and the profile directory: it saves each finished live calibration atomically and activates
// profiles asked for (HTTP). It wakes on the signalfd, the GPIO line fd, its own eventfd (stop,
// jobs), button debounce / hold deadlines and LED pattern changes, and at least every 100 ms to
// follow the box state on the LED.
#pragma once

#include <atomic>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "firmware-app/daemon/calibration_controller.hpp"
#include "firmware-app/daemon/command_result.hpp"
#include "firmware-app/config/config.hpp"
#include "firmware-app/daemon/profile_board.hpp"
#include "firmware-app/storage/profile_store.hpp"
#include "hal/buttons.hpp"
#include "hal/fd.hpp"

namespace facebox {

struct DaemonStatus;

class ControlLoop {
  public:
    // What the loop drives; all thread-safe.
    struct Box {
        std::function<DaemonStatus()> status;
        std::function<void(CalibrationAction, CommandDone)> calibrate;
        std::function<void(const std::string&, CommandDone)> start_take;
        std::function<void(CommandDone)> stop_take;
        std::function<bool()> recording;
        // A loaded profile to make active (answered by the pipeline thread).
        std::function<void(std::shared_ptr<const Profile>, std::string, CommandDone)> activate;
        std::function<std::int64_t()> clock;
    };
    ControlLoop(const Config& config, ProfileStore& store, ProfileBoard& profiles, Box box);
    ~ControlLoop();
    ControlLoop(const ControlLoop&) = delete;
    ControlLoop& operator=(const ControlLoop&) = delete;

    // Opens the panel (`factory`, else the config's [gpio]; a missing chip is a warning).
    void openPanel(const std::function<std::unique_ptr<ButtonPanel>(std::string&)>& factory);
    [[nodiscard]] std::string buttonsText() const;

    // Runs until requestStop() or a signal on `signal_fd` (-1: none). `notify`: sd_notify;
    // `record_at_start`: a take started as soon as the camera streams.
    void run(int signal_fd, bool notify, std::optional<std::string> record_at_start);
    void requestStop();

    // Thread-safe jobs for this thread.
    void saveCalibrated(std::shared_ptr<const Profile> profile);
    void activateProfile(const std::string& name, CommandDone done);

  private:
    void onButton(const ButtonEvent& event);
    void save(std::shared_ptr<const Profile> profile);
    void activateNow(const std::string& name, CommandDone done);

    const Config& config_;
    ProfileStore& store_;
    ProfileBoard& profiles_;
    Box box_;
    std::unique_ptr<ButtonPanel> panel_;
    mutable std::mutex text_mutex_;
    std::string panel_text_;
    EventFd wake_;
    std::atomic<bool> stopping_{false};
    std::mutex job_mutex_;
    std::vector<std::shared_ptr<const Profile>> to_save_;
    std::vector<std::pair<std::string, CommandDone>> activations_;
};

}  // namespace facebox
