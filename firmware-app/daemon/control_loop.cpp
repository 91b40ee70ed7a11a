// The control loop (see control_loop.hpp).
#include "firmware-app/daemon/control_loop.hpp"

#include <poll.h>
#include <spdlog/spdlog.h>
#include <sys/signalfd.h>
#include <systemd/sd-daemon.h>

#include <algorithm>
#include <cerrno>
#include <cinttypes>
#include <cstdio>
#include <cstring>

#include "firmware-app/daemon/daemon.hpp"
#include "hal/lens.hpp"
#include "pipeline/error.hpp"

namespace facebox {

ControlLoop::ControlLoop(const Config& config, ProfileStore& store, ProfileBoard& profiles, Box box)
    : config_(config), store_(store), profiles_(profiles), box_(std::move(box)) {}

ControlLoop::~ControlLoop() = default;

void ControlLoop::openPanel(const std::function<std::unique_ptr<ButtonPanel>(std::string&)>& factory) {
    // Buttons: a missing chip or a busy line is a warning, never fatal.
    std::string warning;
    if (factory) {
        panel_ = factory(warning);
    } else if (config_.gpio) {
        panel_ = openGpioPanel(*config_.gpio, warning);
    } else {
        warning = "no [gpio] section in the config: no buttons (calibrate over HTTP)";
    }
    std::string text;
    if (panel_) {
        text = panel_->description();
        spdlog::info("buttons: {}", text);
        if (!warning.empty()) spdlog::warn("buttons: {}", warning);
    } else {
        text = "none: " + warning;
        spdlog::warn("buttons: {}; running without buttons", warning);
    }
    std::lock_guard lock(text_mutex_);
    panel_text_ = std::move(text);
}

std::string ControlLoop::buttonsText() const {
    std::lock_guard lock(text_mutex_);
    return panel_text_;
}

void ControlLoop::requestStop() {
    stopping_ = true;
    wake_.signal();
}

void ControlLoop::saveCalibrated(std::shared_ptr<const Profile> profile) {
    {
        std::lock_guard lock(job_mutex_);
        to_save_.push_back(std::move(profile));
    }
    wake_.signal();
}

void ControlLoop::activateProfile(const std::string& name, CommandDone done) {
    {
        std::lock_guard lock(job_mutex_);
        activations_.emplace_back(name, std::move(done));
    }
    wake_.signal();
}

void ControlLoop::run(int signal_fd, bool notify, std::optional<std::string> record_at_start) {
    LedPattern led(LedState::NoCamera, 1, box_.clock());
    std::vector<ButtonEvent> events;
    std::int64_t next_status_ns = 0;
    std::optional<BoxState> last_state;

    while (!stopping_) {
        const std::int64_t t = box_.clock();
        // The LED follows the box state (its priority rules are chooseLedState's).
        const DaemonStatus s = box_.status();
        if (record_at_start && s.camera.streaming) {
            // --record: the take starts with the first frames, so its sidecar names the camera.
            box_.start_take(*record_at_start, [](const CommandResult&) {});  // logged by the take thread
            record_at_start.reset();
        }
        if (panel_) {
            led.set(s.led, s.calibration.step + 1, t);
            panel_->setLed(led.levelAt(t));
        }
        if (s.state != last_state) {
            spdlog::info("state: {}", boxStateName(s.state));
            last_state = s.state;
        }
        if (notify && t >= next_status_ns) {
            char text[160];
            std::snprintf(text, sizeof text, "STATUS=%s, %.1f fps, %" PRIu64 " frames%s",
                          std::string(boxStateName(s.state)).c_str(), s.fps, s.frames,
                          s.take.recording ? ", recording" : "");
            sd_notify(0, text);
            next_status_ns = t + 1'000'000'000;
        }

        // Wake for: a signal, a button edge, stop()/jobs, the next LED change or button
        // deadline, and at least every 100 ms to refresh the LED state.
        std::int64_t deadline = t + 100'000'000;
        if (panel_) {
            deadline = std::min(deadline, panel_->nextDeadlineNs());
            deadline = std::min(deadline, led.nextChangeNs(t));
        }
        const int timeout_ms = static_cast<int>(
            std::clamp<std::int64_t>((deadline - t + 999'999) / 1'000'000, 0, 100));
        pollfd fds[3] = {{wake_.fd(), POLLIN, 0},
                         {signal_fd, POLLIN, 0},
                         {panel_ ? panel_->fd() : -1, POLLIN, 0}};
        const int rc = ::poll(fds, 3, timeout_ms);
        if (rc < 0 && errno != EINTR) throw Error(std::string("poll: ") + std::strerror(errno));
        if (fds[1].fd >= 0 && (fds[1].revents & POLLIN) != 0) {
            signalfd_siginfo info{};
            if (::read(signal_fd, &info, sizeof info) == sizeof info) {
                spdlog::info("{}: stopping", strsignal(static_cast<int>(info.ssi_signo)));
            }
            break;
        }
        if ((fds[0].revents & POLLIN) != 0) wake_.drain();
        if (panel_) {
            events.clear();
            const std::int64_t tn = box_.clock();
            if ((fds[2].revents & POLLIN) != 0) panel_->onReadable(tn, events);
            panel_->onTick(tn, events);
            for (const ButtonEvent& e : events) onButton(e);
        }

        // Jobs: finished calibrations to save, profiles to activate.
        std::vector<std::shared_ptr<const Profile>> to_save;
        std::vector<std::pair<std::string, CommandDone>> activations;
        {
            std::lock_guard lock(job_mutex_);
            to_save.swap(to_save_);
            activations.swap(activations_);
        }
        for (auto& p : to_save) save(std::move(p));
        for (auto& [name, done] : activations) activateNow(name, std::move(done));
    }
    if (panel_) panel_->setLed(false);
}

void ControlLoop::onButton(const ButtonEvent& e) {
    // SPEC section 4: REST press / hold 3 s, POSE press / hold 2 s, RECORD press.
    if (e.button == Button::Record) {
        if (e.action != ButtonAction::Press) return;
        const bool recording = box_.recording();
        spdlog::info("button: RECORD ({} the take)", recording ? "stop" : "start");
        auto log = [](const CommandResult& r) {
            if (!r.ok()) spdlog::warn("button: RECORD: {}", r.message);
        };
        if (recording) {
            box_.stop_take(log);
        } else {
            box_.start_take("", log);
        }
        return;
    }
    CalibrationAction action = CalibrationAction::Rest;
    if (e.button == Button::Rest) {
        action = e.action == ButtonAction::Hold ? CalibrationAction::Reset : CalibrationAction::Rest;
    } else {
        action = e.action == ButtonAction::Hold ? CalibrationAction::Back : CalibrationAction::Pose;
    }
    spdlog::info("button: {} {}", e.button == Button::Rest ? "REST" : "POSE",
                 e.action == ButtonAction::Hold ? "held" : "pressed");
    box_.calibrate(action, [](const CommandResult&) {});  // answered (and logged) by the pipeline
}

void ControlLoop::save(std::shared_ptr<const Profile> profile) {
    Profile copy = *profile;
    std::string path;
    std::string error;
    try {
        path = store_.saveAndActivate(copy);
        spdlog::info("calibration complete: profile {} saved to {} and active", copy.name, path);
    } catch (const std::exception& e) {
        error = std::string("calibration complete and active, but not saved: ") + e.what();
        spdlog::error("profile: {}", error);
    }
    for (const std::string& w : copy.quality.warnings) spdlog::warn("profile: {}", w);
    // The pipeline thread made it active already; record its name and where it went.
    profiles_.setSaved(copy.name, path, error);
}

void ControlLoop::activateNow(const std::string& name, CommandDone done) {
    std::string error;
    CommandError kind = CommandError::Refused;
    try {
        const auto known = store_.list();
        if (std::none_of(known.begin(), known.end(),
                         [&](const ProfileEntry& p) { return p.name == name; })) {
            kind = CommandError::NotFound;
            throw Error("no profile '" + name + "' in " + store_.dir());
        }
        store_.activate(name);
        const std::string path = *store_.activePath();
        std::string warning;
        auto profile = loadUsableProfile(path, config_.layout, warning, config_.camera.width,
                                         config_.camera.height,
                                         lensFingerprint(config_.camera.lens));
        if (!profile) throw Error(warning);
        spdlog::info("profile: {} activated", name);
        box_.activate(std::make_shared<const Profile>(std::move(*profile)), path, std::move(done));
        return;
    } catch (const std::exception& e) {
        error = e.what();
    }
    spdlog::warn("profile: cannot activate {}: {}", name, error);
    done(CommandResult::failed(kind, error));
}

}  // namespace facebox
