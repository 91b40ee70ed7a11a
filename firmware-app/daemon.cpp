// The capture daemon (see daemon.hpp and docs/ARCHITECTURE.md).
#include "firmware-app/daemon.hpp"

#include <poll.h>
#include <pthread.h>
#include <signal.h>
#include <spdlog/spdlog.h>
#include <sys/eventfd.h>
#include <sys/inotify.h>
#include <sys/signalfd.h>
#include <systemd/sd-daemon.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cinttypes>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <numeric>

#include "firmware-app/io_error.hpp"
#include "firmware-app/profile_io.hpp"
#include "hal/camera.hpp"
#include "hal/usb_camera.hpp"
#include "hal/v4l2_logic.hpp"
#include "pipeline/error.hpp"

namespace facebox {
namespace {

constexpr std::size_t kTakeQueueFrames = 120;  // 4 s at 30 fps: a slow SD card's stall
constexpr std::size_t kPrintQueueFrames = 8;
constexpr auto kIdleWait = std::chrono::milliseconds(200);

void signalEventFd(int fd) {
    if (fd < 0) return;
    const std::uint64_t one = 1;
    // A full counter (never, in practice) still leaves the fd readable; nothing to handle.
    [[maybe_unused]] const ssize_t n = ::write(fd, &one, sizeof one);
}

void drainEventFd(int fd) {
    std::uint64_t value = 0;
    [[maybe_unused]] const ssize_t n = ::read(fd, &value, sizeof value);
}

// A CommandDone that fulfils a future (the tests' and the command line's form of a command).
std::pair<CommandDone, std::future<CommandResult>> futureDone() {
    auto promise = std::make_shared<std::promise<CommandResult>>();
    std::future<CommandResult> future = promise->get_future();
    return {[promise](const CommandResult& r) { promise->set_value(r); }, std::move(future)};
}

CommandResult stoppingResult() {
    return CommandResult::failed(CommandError::Unavailable, "the daemon is stopping");
}

const char* actionName(CalibrationAction a) {
    switch (a) {
        case CalibrationAction::Rest:
            return "rest";
        case CalibrationAction::Pose:
            return "pose";
        case CalibrationAction::Back:
            return "back";
        case CalibrationAction::Reset:
            return "reset";
    }
    return "?";
}

void printFrame(const Layout& layout, const FrameResult& r, std::vector<int>& order) {
    std::iota(order.begin(), order.end(), 0);
    const auto top = std::min<std::size_t>(5, order.size());
    std::partial_sort(order.begin(), order.begin() + static_cast<std::ptrdiff_t>(top), order.end(),
                      [&](int a, int b) { return r.weights[a] > r.weights[b]; });
    std::printf("frame %6" PRIu64 "  t %8.3f s  lost %2d |", r.frame,
                static_cast<double>(r.timestamp_ns) * 1e-9, r.lost);
    for (std::size_t k = 0; k < top; ++k) {
        const int i = order[k];
        if (r.weights[i] < 0.02F) break;
        std::printf("  %s %.2f", layout.blendshapes[i].name.c_str(), r.weights[i]);
    }
    std::printf("\n");
    std::fflush(stdout);
}

}  // namespace

std::string textHash(const std::string& text) {
    std::uint64_t h = 1469598103934665603ULL;
    for (unsigned char c : text) {
        h ^= c;
        h *= 1099511628211ULL;
    }
    char buf[17];
    std::snprintf(buf, sizeof buf, "%016" PRIx64, h);
    return buf;
}

Daemon::Daemon(DaemonOptions options)
    : options_(std::move(options)), store_(options_.config.calibration.profile_dir) {
    start_ns_ = now();
    if (options_.handle_signals) {
        // Blocked here, on the thread that will call run(), before any thread of ours or of a
        // library (libcamera, libusb, the network loop) starts: every thread inherits the mask,
        // so SIGTERM / SIGINT reach only the signalfd in the control loop and never kill the
        // process half-way through closing a take.
        sigset_t mask;
        sigemptyset(&mask);
        sigaddset(&mask, SIGTERM);
        sigaddset(&mask, SIGINT);
        pthread_sigmask(SIG_BLOCK, &mask, nullptr);
    }
    control_wake_fd_ = ::eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
    camera_wake_fd_ = ::eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
    if (control_wake_fd_ < 0 || camera_wake_fd_ < 0) {
        throw Error(std::string("eventfd: ") + std::strerror(errno));
    }
    const Config& config = options_.config;

    CameraFactory factory = options_.camera_factory;
    if (!factory) {
        const CameraConfig cam = config.camera;
        const Layout* layout = &options_.config.layout;
        factory = [cam, layout] { return makeCamera(cam, layout); };
    }
    CameraManagerOptions camera_options = options_.camera_options;
    if (!camera_options.on_timeout) {
        // A USB camera that keeps timing out (a wedged UVC firmware) gets a USB reset between
        // close and reopen, once a minute at most. Runs on the camera thread.
        camera_options.on_timeout = [this](const CameraStatus& st) {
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
    camera_ = std::make_unique<CameraManager>(factory, camera_options);

    // Takes a crash or power cut left open are closed and listed before anything records.
    std::vector<TakeInfo> recovered;
    try {
        recovered = recoverTakes(config.recording.dir, &config.layout, options_.config_hash);
    } catch (const std::exception& e) {
        spdlog::warn("takes: cannot check {} for interrupted takes: {}", config.recording.dir,
                     e.what());
    }
    for (const TakeInfo& t : recovered) {
        spdlog::warn("takes: {} was cut off (crash or power cut); recovered {} frames, {:.1f} s",
                     t.id, t.frames, t.duration_s);
    }

    // The profile: given, else the active one in profile_dir.
    std::shared_ptr<const Profile> profile = options_.initial_profile;
    std::string profile_path = options_.initial_profile_origin;
    std::string profile_error;
    if (!profile) {
        if (const auto path = store_.activePath()) {
            std::string warning;
            if (auto p = loadUsableProfile(*path, config.layout, warning)) {
                profile = std::make_shared<const Profile>(std::move(*p));
                profile_path = *path;
            } else {
                profile_error = "active profile not used: " + warning;
                spdlog::warn("profile: {}", profile_error);
            }
        }
    }
    if (profile) {
        spdlog::info("profile: {} ({})", profile->name.empty() ? "unnamed" : profile->name,
                     profile_path);
        for (const std::string& w : profile->quality.warnings) spdlog::warn("profile: {}", w);
    } else {
        spdlog::warn(
            "no calibration profile: tracking only, weights stay 0 until the actor is "
            "calibrated (REST, then POSE for each group)");
    }

    FrameResult prototype = makeFrameResult(config.layout);
    preview_result_ = prototype;
    take_queue_ = std::make_shared<DropOldestQueue<FrameResult>>(kTakeQueueFrames, prototype);
    if (options_.print) {
        print_queue_ = std::make_shared<DropOldestQueue<FrameResult>>(kPrintQueueFrames, prototype);
        consumers_.push_back({"print", print_queue_});
    }

    std::lock_guard lock(status_mutex_);
    status_.latest = prototype;
    status_.take.recovered = recovered;
    status_.profile_error = profile_error;
    active_profile_ = profile;
    if (profile) {
        status_.profile = profile->name;
        status_.profile_path = profile_path;
        status_.profile_warnings = profile->quality.warnings;
    }
}

Daemon::~Daemon() {
    stop();
    for (std::thread& t : threads_) {
        if (t.joinable()) t.join();
    }
    if (camera_closed_.valid()) camera_closed_.wait();  // the closing thread uses *this
    if (control_wake_fd_ >= 0) ::close(control_wake_fd_);
    if (camera_wake_fd_ >= 0) ::close(camera_wake_fd_);
}

std::int64_t Daemon::now() const {
    return options_.clock ? options_.clock() : monotonicNowNs();
}

std::shared_ptr<DropOldestQueue<FrameResult>> Daemon::addConsumer(const std::string& name,
                                                                  std::size_t capacity) {
    auto queue = std::make_shared<DropOldestQueue<FrameResult>>(
        capacity, makeFrameResult(options_.config.layout));
    consumers_.push_back({name, queue});
    return queue;
}

void Daemon::stop() {
    stopping_ = true;  // idempotent: every wake-up below is harmless twice
    signalEventFd(control_wake_fd_);
    signalEventFd(camera_wake_fd_);
    frames_.close();
    take_cv_.notify_all();
}

void Daemon::setPreviewWanted(bool wanted, double max_fps) {
    if (max_fps > 0) {
        preview_interval_ns_ = static_cast<std::int64_t>(1e9 / max_fps);
    }
    preview_wanted_ = wanted;
}

bool Daemon::takePreview(std::vector<std::uint8_t>& bytes, FrameView& view, FrameResult& result,
                         std::chrono::milliseconds timeout) {
    std::unique_lock lock(preview_mutex_);
    if (!preview_cv_.wait_for(lock, timeout, [&] { return preview_fresh_ || preview_wake_; })) {
        return false;
    }
    preview_wake_ = false;
    if (!preview_fresh_) return false;
    bytes.swap(preview_bytes_);
    view = preview_view_;
    result = preview_result_;
    preview_fresh_ = false;
    return true;
}

void Daemon::wakePreview() {
    {
        std::lock_guard lock(preview_mutex_);
        preview_wake_ = true;
    }
    preview_cv_.notify_all();
}

void Daemon::wakeControl() {
    signalEventFd(control_wake_fd_);
}

// --- commands ----------------------------------------------------------------------------

void Daemon::calibrate(CalibrationAction action, CommandDone done) {
    if (stopping_) {
        done(stoppingResult());
        return;
    }
    Command c{Command::Kind::Calibrate};
    c.action = action;
    c.done = std::move(done);
    std::lock_guard lock(command_mutex_);
    commands_.push_back(std::move(c));
}

void Daemon::startTake(const std::string& name, CommandDone done) {
    {
        std::lock_guard lock(take_mutex_);
        take_commands_.push_back(TakeCommand{true, name, std::move(done)});
    }
    take_cv_.notify_all();
}

void Daemon::stopTake(CommandDone done) {
    {
        std::lock_guard lock(take_mutex_);
        take_commands_.push_back(TakeCommand{false, {}, std::move(done)});
    }
    take_cv_.notify_all();
}

void Daemon::activateProfile(const std::string& name, CommandDone done) {
    {
        std::lock_guard lock(job_mutex_);
        activations_.emplace_back(name, std::move(done));
    }
    wakeControl();
}

std::future<CommandResult> Daemon::calibrate(CalibrationAction action) {
    auto [done, future] = futureDone();
    calibrate(action, std::move(done));
    return std::move(future);
}

std::future<CommandResult> Daemon::startTake(const std::string& name) {
    auto [done, future] = futureDone();
    startTake(name, std::move(done));
    return std::move(future);
}

std::future<CommandResult> Daemon::stopTake() {
    auto [done, future] = futureDone();
    stopTake(std::move(done));
    return std::move(future);
}

std::future<CommandResult> Daemon::activateProfile(const std::string& name) {
    auto [done, future] = futureDone();
    activateProfile(name, std::move(done));
    return std::move(future);
}

std::vector<ProfileEntry> Daemon::profiles() const {
    return store_.list();
}

void Daemon::applyCommand(Command& command, Pipeline& pipeline,
                          CalibrationController& calibration) {
    switch (command.kind) {
        case Command::Kind::Calibrate: {
            std::string refusal = calibration.apply(command.action);
            if (refusal.empty()) {
                spdlog::info("calibration: {}", actionName(command.action));
                command.done(CommandResult::done());
            } else {
                spdlog::warn("calibration: {} refused: {}", actionName(command.action), refusal);
                command.done(CommandResult::failed(CommandError::Refused, std::move(refusal)));
            }
            break;
        }
        case Command::Kind::ActivateProfile:
            pipeline.setProfile(command.profile, true);
            setActiveProfile(command.profile, command.profile_path, std::move(command.warnings));
            command.done(CommandResult::done());
            break;
    }
}

void Daemon::setActiveProfile(std::shared_ptr<const Profile> profile, const std::string& path,
                              std::vector<std::string> warnings) {
    std::lock_guard lock(status_mutex_);
    active_profile_ = profile;
    status_.profile = profile ? profile->name : "";
    status_.profile_path = path;
    status_.profile_warnings = std::move(warnings);
}

// --- status ------------------------------------------------------------------------------

BoxState Daemon::boxState(const DaemonStatus& s) const {
    if (!s.camera.streaming) return BoxState::NoCamera;
    if (s.calibration.active) return BoxState::Calibrating;
    if (!s.have_result) return BoxState::Searching;
    // Tracking while most markers are found; a face out of view or covered reads as searching.
    return s.latest.lost * 2 > static_cast<int>(s.latest.markers.size()) ? BoxState::Searching
                                                                          : BoxState::Tracking;
}

DaemonStatus Daemon::status() const {
    DaemonStatus s;
    {
        std::lock_guard lock(status_mutex_);
        s = status_;
    }
    s.camera = camera_->status();
    s.frames_replaced = frames_.replaced();
    s.take.dropped = take_queue_->dropped();
    s.consumers.clear();
    s.consumers.push_back({"takes", take_queue_->pushed(), take_queue_->dropped()});
    for (const Consumer& c : consumers_) {
        s.consumers.push_back({c.name, c.queue->pushed(), c.queue->dropped()});
    }
    // A result older than 2 s is from a camera that went away: do not show it as tracking.
    s.state = boxState(s);
    // Calibrating step N blinks N times: the rest pose is step 1, group g is step g + 1.
    s.led = chooseLedState(s.camera.streaming, s.state == BoxState::Tracking, s.take.recording,
                           s.calibration.active ? s.calibration.step + 1 : 0, s.take.failed);
    s.uptime_ns = now() - start_ns_;
    return s;
}

// --- threads -----------------------------------------------------------------------------

int Daemon::run() {
    sigset_t mask;
    sigemptyset(&mask);
    sigaddset(&mask, SIGTERM);
    sigaddset(&mask, SIGINT);
    int signal_fd = -1;
    if (options_.handle_signals) {
        // Already blocked by the constructor (and again here, should run() be called from
        // another thread); they arrive only through the signalfd, in the control loop.
        pthread_sigmask(SIG_BLOCK, &mask, nullptr);
        signal_fd = ::signalfd(-1, &mask, SFD_CLOEXEC | SFD_NONBLOCK);
        if (signal_fd < 0) throw Error(std::string("signalfd: ") + std::strerror(errno));
    }

    // Buttons: a missing chip or a busy line is a warning, never fatal.
    std::string warning;
    if (options_.panel_factory) {
        panel_ = options_.panel_factory(warning);
    } else if (options_.config.gpio) {
        panel_ = openGpioPanel(*options_.config.gpio, warning);
    } else {
        warning = "no [gpio] section in the config: no buttons (calibrate over HTTP)";
    }
    if (panel_) {
        panel_text_ = panel_->description();
        spdlog::info("buttons: {}", panel_text_);
        if (!warning.empty()) spdlog::warn("buttons: {}", warning);
    } else {
        panel_text_ = "none: " + warning;
        spdlog::warn("buttons: {}; running without buttons", warning);
    }
    {
        std::lock_guard lock(status_mutex_);
        status_.buttons = panel_text_;
    }

    // USB hotplug: a camera plugged in is reopened at once instead of at the next 1 s retry.
    std::unique_ptr<UsbHotplug> hotplug;
    if (options_.config.camera.source.rfind("v4l2:", 0) == 0) {
        std::string error;
        std::optional<std::pair<std::uint16_t, std::uint16_t>> filter;
        if (auto src = v4l2::parseV4l2Source(options_.config.camera.source, error);
            src && src->usb) {
            filter = std::make_pair(src->usb->vendor, src->usb->product);
        }
        std::string hotplug_warning;
        hotplug = UsbHotplug::start(
            filter,
            [this](const UsbEvent& e) {
                if (!e.repeat) {
                    spdlog::info("usb: {:04x}:{:04x} {} (bus {} address {})", e.vendor_id,
                                 e.product_id, e.arrived ? "plugged in" : "removed", e.bus,
                                 e.address);
                }
                camera_->poke();
            },
            hotplug_warning);
        std::lock_guard lock(status_mutex_);
        status_.usb_hotplug = hotplug ? "on" : "off: " + hotplug_warning;
        if (!hotplug)
            spdlog::warn("usb hotplug: {}; reconnects wait for the 1 s retry", hotplug_warning);
    }

    threads_.emplace_back([this] { cameraLoop(); });
    threads_.emplace_back([this] { pipelineLoop(); });
    threads_.emplace_back([this] { takeLoop(); });
    if (print_queue_) threads_.emplace_back([this] { printLoop(); });

    if (options_.notify_systemd) {
        sd_notify(0, "READY=1\nSTATUS=started, waiting for the camera");
    }

    const int exit_code = [&] {
        try {
            controlLoop(signal_fd);
            return 0;
        } catch (const std::exception& e) {
            spdlog::error("control loop: {}", e.what());
            return 3;
        }
    }();

    if (options_.notify_systemd) sd_notify(0, "STOPPING=1");
    stop();
    for (std::thread& t : threads_) {
        if (t.joinable()) t.join();
    }
    threads_.clear();
    hotplug.reset();
    // The camera is closed with a deadline: every take is closed and every profile saved by
    // now, and a driver (or libcamera under load) that takes seconds to stop must not hold the
    // box past systemd's stop timeout. If it is stuck, shutdownStuck() tells the caller to
    // exit without waiting; the kernel releases the device with the process.
    {
        auto done = std::make_shared<std::promise<void>>();
        camera_closed_ = done->get_future().share();
        std::thread([this, done] {
            camera_->camera().close();
            done->set_value();
        }).detach();
        if (camera_closed_.wait_for(std::chrono::milliseconds(1500)) != std::future_status::ready) {
            spdlog::warn("camera: still closing after 1.5 s; leaving it to the kernel");
            shutdown_stuck_ = true;
        }
    }
    if (signal_fd >= 0) ::close(signal_fd);
    const DaemonStatus s = status();
    spdlog::info("stopped after {} frames ({} camera frames replaced, {} camera losses)", s.frames,
                 s.frames_replaced, s.camera.losses);
    return exit_code;
}

void Daemon::controlLoop(int signal_fd) {
    LedPattern led(LedState::NoCamera, 1, now());
    std::vector<ButtonEvent> events;
    std::int64_t next_status_ns = 0;
    std::optional<BoxState> last_state;
    // --record: the take starts with the first frames, so its sidecar names the camera.
    std::optional<std::string> record_at_start = options_.record_at_start;

    while (!stopping_) {
        const std::int64_t t = now();
        // The LED follows the box state (its priority rules are chooseLedState's).
        const DaemonStatus s = status();
        if (record_at_start && s.camera.streaming) {
            startTake(*record_at_start, [](const CommandResult&) {});  // the take thread logs it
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
        if (options_.notify_systemd && t >= next_status_ns) {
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
        pollfd fds[3] = {{control_wake_fd_, POLLIN, 0},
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
        if ((fds[0].revents & POLLIN) != 0) drainEventFd(control_wake_fd_);
        if (panel_) {
            events.clear();
            const std::int64_t tn = now();
            if ((fds[2].revents & POLLIN) != 0) panel_->onReadable(tn, events);
            panel_->onTick(tn, events);
            for (const ButtonEvent& e : events) onButton(e);
        }

        // Jobs: finished calibrations to save, profiles to activate.
        std::vector<std::shared_ptr<const Profile>> to_save;
        std::vector<std::pair<std::string, CommandDone>> activations;
        {
            std::lock_guard lock(job_mutex_);
            to_save.swap(profiles_to_save_);
            activations.swap(activations_);
        }
        for (auto& p : to_save) saveFinishedProfile(std::move(p));
        for (auto& [name, done] : activations) {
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
                auto profile = loadUsableProfile(path, options_.config.layout, warning);
                if (!profile) throw Error(warning);
                Command c{Command::Kind::ActivateProfile};
                c.profile = std::make_shared<const Profile>(std::move(*profile));
                c.profile_path = path;
                c.warnings = c.profile->quality.warnings;
                spdlog::info("profile: {} activated", name);
                c.done = std::move(done);
                std::lock_guard lock(command_mutex_);
                commands_.push_back(std::move(c));
                continue;
            } catch (const std::exception& e) {
                error = e.what();
            }
            spdlog::warn("profile: cannot activate {}: {}", name, error);
            done(CommandResult::failed(kind, error));
        }
    }
    if (panel_) panel_->setLed(false);
}

void Daemon::onButton(const ButtonEvent& e) {
    // SPEC section 4: REST press / hold 3 s, POSE press / hold 2 s, RECORD press.
    if (e.button == Button::Record) {
        if (e.action != ButtonAction::Press) return;
        const bool recording = recording_.load();
        spdlog::info("button: RECORD ({} the take)", recording ? "stop" : "start");
        auto log = [](const CommandResult& r) {
            if (!r.ok()) spdlog::warn("button: RECORD: {}", r.message);
        };
        if (recording) {
            stopTake(log);
        } else {
            startTake("", log);
        }
        return;
    }
    CalibrationAction action = CalibrationAction::Rest;
    if (e.button == Button::Rest) {
        action =
            e.action == ButtonAction::Hold ? CalibrationAction::Reset : CalibrationAction::Rest;
    } else {
        action = e.action == ButtonAction::Hold ? CalibrationAction::Back : CalibrationAction::Pose;
    }
    spdlog::info("button: {} {}", e.button == Button::Rest ? "REST" : "POSE",
                 e.action == ButtonAction::Hold ? "held" : "pressed");
    calibrate(action, [](const CommandResult&) {});  // answered (and logged) by the pipeline thread
}

void Daemon::saveFinishedProfile(std::shared_ptr<const Profile> profile) {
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
    std::lock_guard lock(status_mutex_);
    // The pipeline thread made it active already; record its name and where it went.
    status_.profile = copy.name;
    status_.profile_path = path;
    status_.profile_warnings = copy.quality.warnings;
    status_.profile_error = error;
}

void Daemon::cameraLoop() {
    CameraManager& mgr = *camera_;
    FrameRef ref;
    CameraState last = mgr.state();
    std::string last_error;
    // A device node appearing in /dev (a camera plugged in, a driver bound again, USB or not)
    // retries at once instead of at the next 1 s tick: inotify on /dev, names video* / media*.
    // Without inotify the 1 s retry still finds it.
    const int dev_watch = ::inotify_init1(IN_NONBLOCK | IN_CLOEXEC);
    if (dev_watch >= 0 && ::inotify_add_watch(dev_watch, "/dev", IN_CREATE | IN_ATTRIB) < 0) {
        spdlog::debug("inotify on /dev: {}", std::strerror(errno));
    }
    alignas(inotify_event) char events[4096];
    while (!stopping_) {
        pollfd fds[4] = {{mgr.frameFd(), POLLIN, 0},
                         {mgr.wakeFd(), POLLIN, 0},
                         {camera_wake_fd_, POLLIN, 0},
                         {mgr.state() == CameraState::Streaming ? -1 : dev_watch, POLLIN, 0}};
        const int timeout = std::min(mgr.timeoutMs(), 1000);
        const int rc = ::poll(fds, 4, timeout);
        if (stopping_) break;
        if (fds[3].fd >= 0 && (fds[3].revents & POLLIN) != 0) {
            bool camera_node = false;
            ssize_t n = 0;
            while ((n = ::read(dev_watch, events, sizeof events)) > 0) {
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
            camera_fps_.store(st.streaming ? st.info.fps : 0.0, std::memory_order_relaxed);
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
    if (dev_watch >= 0) ::close(dev_watch);
}

void Daemon::pipelineLoop() {
    const Config& config = options_.config;
    Pipeline pipeline(config.layout, config.pipeline);
    std::shared_ptr<const Profile> profile;
    {
        std::lock_guard lock(status_mutex_);
        profile = active_profile_;
    }
    pipeline.setProfile(profile, true);
    CalibrationController calibration(config.layout, config.calibration.capture_frames);
    FrameResult result = pipeline.makeResult();
    FrameRef ref;
    std::vector<Command> commands;
    commands.reserve(16);
    std::vector<std::uint8_t> preview_scratch;
    std::int64_t next_preview_ns = 0;

    // WATCHDOG=1 from this loop: a pipeline stuck in a frame stops the pings and systemd
    // restarts the service. It wakes at least every 200 ms, with or without frames.
    std::uint64_t watchdog_us = 0;
    const bool watchdog = options_.notify_systemd && sd_watchdog_enabled(0, &watchdog_us) > 0;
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
        for (Command& c : commands) applyCommand(c, pipeline, calibration);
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
            const bool preview =
                preview_wanted_.load(std::memory_order_relaxed) && t >= next_preview_ns;
            FrameView preview_view;
            if (preview) preview_view = copyFrame(ref.view(), preview_scratch);  // sized once
            ref.reset();  // the buffer goes back to the camera before anything else
            calibration.onFrame(result);
            if (std::optional<Profile> finished = calibration.takeProfile()) {
                // Active at once; saved by the control thread (file I/O stays off this one).
                finished->name = ProfileStore::timeName();
                auto p = std::make_shared<const Profile>(std::move(*finished));
                pipeline.setProfile(p, false);
                setActiveProfile(p, "", p->quality.warnings);
                {
                    std::lock_guard lock(job_mutex_);
                    profiles_to_save_.push_back(p);
                }
                wakeControl();
            }
            if (preview) {
                {
                    std::lock_guard lock(preview_mutex_);
                    preview_bytes_.swap(preview_scratch);  // O(1); the view follows the buffer
                    preview_view_ = preview_view;
                    preview_result_ = result;
                    preview_fresh_ = true;
                }
                preview_cv_.notify_one();
                next_preview_ns = t + preview_interval_ns_.load(std::memory_order_relaxed);
            }
            ++frames;
            ++fps_window_frames;
            if (recording_.load(std::memory_order_relaxed)) take_queue_->push(result);
            for (const Consumer& c : consumers_) c.queue->push(result);
        }

        const bool calibration_changed = calibration.revision() != calibration_revision;
        CalibrationStatus calibration_status;
        if (calibration_changed) {
            calibration_status = calibration.status();  // allocates: only when it changed
            calibration_revision = calibration.revision();
        }
        std::lock_guard lock(status_mutex_);
        if (got) {
            status_.latest = result;  // same sizes: copy-assignment reuses the capacity
            status_.have_result = true;
            status_.latest_arrival_ns = t;
        }
        status_.frames = frames;
        status_.fps = fps;
        if (calibration_changed) status_.calibration = std::move(calibration_status);
        status_.calibration.captured_frames = calibration.capturedFrames();
        if (!got)
            status_.have_result =
                status_.have_result && t - status_.latest_arrival_ns < 2'000'000'000;
        if (options_.max_frames >= 0 && frames >= static_cast<std::uint64_t>(options_.max_frames)) {
            stop();  // the control loop wakes up and shuts everything down
        }
    }
    // Commands that arrived too late still get an answer.
    std::lock_guard lock(command_mutex_);
    for (Command& c : commands_) c.done(stoppingResult());
    commands_.clear();
}

void Daemon::takeLoop() {
    const Config& config = options_.config;
    std::optional<TakeWriter> take;
    FrameResult frame = makeFrameResult(config.layout);
    std::vector<TakeCommand> commands;
    const std::int64_t min_free = config.recording.min_free_mb * 1024 * 1024;

    auto publish = [&](const TakeInfo& info, bool recording) {
        std::lock_guard lock(status_mutex_);
        status_.take.recording = recording;
        status_.take.current = info;
    };
    // A write that failed (full or read-only disk, a card pulled): the take stops as "failed"
    // with the reason, the weights keep streaming, nothing escapes the thread.
    auto failTake = [&](const std::string& why) {
        if (!take) return;
        recording_ = false;
        take->fail(why);
        const TakeInfo info = take->info();
        take.reset();
        spdlog::error("take {} failed after {} frames ({:.1f} s): {}", info.id, info.frames,
                      info.duration_s, why);
        std::lock_guard lock(status_mutex_);
        status_.take.recording = false;
        status_.take.current = info;
        status_.take.failed = true;
        status_.take.last_error = "take " + info.id + " failed: " + why;
    };
    auto closeTake = [&] {
        if (!take) return;
        try {
            // Frames published before the stop still belong to the take.
            while (take_queue_->pop(frame, std::chrono::milliseconds(0))) take->add(frame);
            take->close();
        } catch (const std::exception& e) {
            failTake(e.what());
            return;
        }
        const TakeInfo info = take->info();
        spdlog::info("take {} stopped: {} frames, {:.1f} s", info.id, info.frames, info.duration_s);
        take.reset();
        publish(info, false);
    };
    auto startTake = [&](const std::string& name) -> CommandResult {
        bool read_only = false;
        const std::int64_t free = freeBytes(config.recording.dir, &read_only);
        if (read_only || (min_free > 0 && free >= 0 && free < min_free)) {
            const std::string why =
                read_only ? "the disk of " + config.recording.dir + " is mounted read-only"
                          : "only " + std::to_string(free / (1024 * 1024)) +
                                " MB free on the disk of " + config.recording.dir +
                                " (recording.min_free_mb = " +
                                std::to_string(config.recording.min_free_mb) + ")";
            spdlog::error("take: cannot start: {}", why);
            std::lock_guard lock(status_mutex_);
            status_.take.last_error = why;
            return CommandResult::failed(CommandError::NoSpace, why);
        }
        TakeMeta meta;
        meta.name = name;
        meta.config_hash = options_.config_hash;
        const CameraStatus cam = camera_->status();
        meta.camera = cam.info.description;
        meta.fps = cam.info.fps > 0 ? cam.info.fps : config.camera.fps;
        {
            std::lock_guard lock(status_mutex_);
            meta.profile = status_.profile;
        }
        try {
            take.emplace(config.recording.dir, config.layout, meta);
        } catch (const std::exception& e) {
            take.reset();
            spdlog::error("take: cannot start: {}", e.what());
            std::lock_guard lock(status_mutex_);
            status_.take.last_error = e.what();
            const auto* io = dynamic_cast<const IoError*>(&e);
            return CommandResult::failed(io != nullptr && io->noSpace() ? CommandError::NoSpace
                                                                         : CommandError::Internal,
                                         e.what());
        }
        recording_ = true;
        spdlog::info("take {} recording into {}", take->info().id, take->info().path);
        std::lock_guard lock(status_mutex_);
        status_.take.recording = true;
        status_.take.current = take->info();
        status_.take.last_error.clear();
        status_.take.failed = false;
        return CommandResult::done();
    };

    while (true) {
        {
            std::unique_lock lock(take_mutex_);
            commands.swap(take_commands_);
        }
        for (TakeCommand& c : commands) {
            if (!c.start) {
                if (!take) {
                    c.done(CommandResult::failed(CommandError::Refused, "not recording"));
                    continue;
                }
                recording_ = false;
                closeTake();
                c.done(CommandResult::done());
                continue;
            }
            if (take) {
                c.done(CommandResult::failed(CommandError::Refused,
                                             "already recording " + take->info().id));
                continue;
            }
            c.done(startTake(c.name));
        }
        commands.clear();
        if (stopping_) break;

        if (take) {
            // Rows as frames arrive; fdatasync at least every 0.5 s (power-cut bound).
            try {
                if (take_queue_->pop(frame, std::chrono::milliseconds(100))) take->add(frame);
                if (take->syncDue()) {
                    take->sync();
                    publish(take->info(), true);
                    // Stopped while the rows still end whole, before the disk is really full.
                    const std::int64_t free = min_free > 0 ? freeBytes(config.recording.dir) : -1;
                    if (free >= 0 && free < min_free / 2) {
                        failTake("disk nearly full: " + std::to_string(free / (1024 * 1024)) +
                                 " MB free on the disk of " + config.recording.dir);
                    }
                }
            } catch (const std::exception& e) {
                failTake(e.what());
            }
        } else {
            std::unique_lock lock(take_mutex_);
            take_cv_.wait_for(lock, std::chrono::milliseconds(200),
                              [&] { return !take_commands_.empty() || stopping_.load(); });
        }
    }
    recording_ = false;
    closeTake();
    std::lock_guard lock(take_mutex_);
    for (TakeCommand& c : take_commands_) c.done(stoppingResult());
    take_commands_.clear();
}

void Daemon::printLoop() {
    const Config& config = options_.config;
    FrameResult frame = makeFrameResult(config.layout);
    std::vector<int> order(config.layout.blendshapes.size());
    std::uint64_t n = 0;
    while (!stopping_ || print_queue_->size() > 0) {
        if (!print_queue_->pop(frame, kIdleWait)) continue;
        if (n++ % static_cast<std::uint64_t>(std::max(1, options_.print_every)) == 0) {
            printFrame(config.layout, frame, order);
        }
    }
}

}  // namespace facebox
