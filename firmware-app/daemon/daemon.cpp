// The capture daemon: its services wired together (see daemon.hpp, docs/ARCHITECTURE.md).
#include "firmware-app/daemon/daemon.hpp"

#include <unistd.h>

#include <pthread.h>
#include <signal.h>
#include <spdlog/spdlog.h>
#include <sys/signalfd.h>
#include <systemd/sd-daemon.h>

#include <cerrno>
#include <cinttypes>
#include <cstdio>
#include <cstring>

#include "firmware-app/config/box_name.hpp"
#include "firmware-app/daemon/camera_service.hpp"
#include "firmware-app/daemon/control_loop.hpp"
#include "firmware-app/daemon/pipeline_loop.hpp"
#include "firmware-app/daemon/preview_tap.hpp"
#include "firmware-app/daemon/printer.hpp"
#include "firmware-app/daemon/profile_board.hpp"
#include "firmware-app/storage/profile_io.hpp"
#include "hal/clock.hpp"
#include "hal/fd.hpp"
#include "hal/lens.hpp"
#include "hal/ltc_input.hpp"
#include "pipeline/error.hpp"

namespace facebox {
namespace {

// A CommandDone that fulfils a future (the tests' and the command line's form of a command).
std::pair<CommandDone, std::future<CommandResult>> futureDone() {
    auto promise = std::make_shared<std::promise<CommandResult>>();
    std::future<CommandResult> future = promise->get_future();
    return {[promise](const CommandResult& r) { promise->set_value(r); }, std::move(future)};
}

CommandResult stoppingResult() {
    return CommandResult::failed(CommandError::Unavailable, "the daemon is stopping");
}

sigset_t stopSignals() {
    sigset_t mask;
    sigemptyset(&mask);
    sigaddset(&mask, SIGTERM);
    sigaddset(&mask, SIGINT);
    return mask;
}

BoxState boxState(const DaemonStatus& s) {
    if (!s.camera.streaming) return BoxState::NoCamera;
    if (s.calibration.active) return BoxState::Calibrating;
    if (!s.have_result) return BoxState::Searching;
    // Tracking while most markers are found; a face out of view or covered reads as searching.
    return s.latest.lost * 2 > static_cast<int>(s.latest.markers.size()) ? BoxState::Searching
                                                                          : BoxState::Tracking;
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
    // The box name, resolved once for everything the daemon builds (the take subject...).
    options_.config.box.name = resolveBoxName(options_.config.box);
    start_ns_ = now();
    if (options_.handle_signals) {
        // Blocked here, on the thread that will call run(), before any thread of ours or of a
        // library (libcamera, libusb, the network loop) starts: every thread inherits the mask,
        // so SIGTERM / SIGINT reach only the signalfd in the control loop and never kill the
        // process half-way through closing a take.
        const sigset_t mask = stopSignals();
        pthread_sigmask(SIG_BLOCK, &mask, nullptr);
    }
    const Config& config = options_.config;
    box_name_ = resolveBoxName(config.box);
    profiles_ = std::make_unique<ProfileBoard>();
    timecode_ = std::make_unique<TimecodeClock>(config.timecode.rate);
    if (config.timecode.source == TimecodeSource::Ltc) {
        ltc_ = std::make_unique<LtcInput>(config.timecode.ltc_device, config.timecode.ltc_sample_rate,
                                          config.timecode.rate);
        timecode_->setLtc(&ltc_->reference());
    }
    preview_ = std::make_unique<PreviewTap>(makeFrameResult(config.layout));
    camera_ = std::make_unique<CameraService>(config, options_.camera_factory,
                                              options_.camera_options, frames_);
    takes_ = std::make_unique<TakeRecorder>(config, options_.config_hash, [this] {
        const CameraStatus cam = camera_->status();
        return TakeRecorder::Meta{cam.info.description, cam.info.fps, profiles_->get().name,
                                  box_name_};
    });
    // Takes a crash or power cut left open are closed and listed before anything records.
    takes_->recover();
    // A profile save cut off by a power cut leaves its temporary files (the profile itself is
    // the old one or the new one, whole): cleared away at the next start.
    if (const int n = removeStaleTempFiles(config.calibration.profile_dir); n > 0) {
        spdlog::info("profiles: removed {} temporary file(s) of an interrupted save", n);
    }

    // The profile: given, else the active one in profile_dir.
    std::shared_ptr<const Profile> profile = options_.initial_profile;
    std::string profile_path = options_.initial_profile_origin;
    if (!profile) {
        if (const auto path = store_.activePath()) {
            std::string warning;
            if (auto p = loadUsableProfile(*path, config.layout, warning, config.camera.width,
                                           config.camera.height,
                                           lensFingerprint(config.camera.lens))) {
                profile = std::make_shared<const Profile>(std::move(*p));
                profile_path = *path;
            } else {
                profiles_->setError("active profile not used: " + warning);
                spdlog::warn("profile: active profile not used: {}", warning);
            }
        }
    }
    if (profile) {
        spdlog::info("profile: {} ({})", profile->name.empty() ? "unnamed" : profile->name,
                     profile_path);
        for (const std::string& w : profile->quality.warnings) spdlog::warn("profile: {}", w);
        profiles_->setActive(profile, profile_path);
    } else {
        spdlog::warn(
            "no calibration profile: tracking only, weights stay 0 until the actor is "
            "calibrated (REST, then POSE for each group and eye step)");
    }

    pipeline_ = std::make_unique<PipelineLoop>(
        config, frames_, *takes_, *preview_, *profiles_, *timecode_,
        PipelineLoop::Hooks{[this](std::shared_ptr<const Profile> p) { control_->saveCalibrated(std::move(p)); },
                            [this] { stop(); }});
    control_ = std::make_unique<ControlLoop>(
        config, store_, *profiles_,
        ControlLoop::Box{
            [this] { return status(); },
            [this](CalibrationAction a, CommandDone d) { calibrate(a, std::move(d)); },
            [this](const std::string& n, CommandDone d) { startTake(n, std::move(d)); },
            [this](CommandDone d) { stopTake(std::move(d)); },
            [this] { return takes_->recording(); },
            [this](std::shared_ptr<const Profile> p, std::string path, CommandDone d) {
                pipeline_->activate(std::move(p), std::move(path), std::move(d));
            },
            [this] { return now(); }});
    if (options_.print) {
        printer_ = std::make_unique<Printer>(config.layout, options_.print_every);
        pipeline_->addConsumer({"print", printer_->queue()});
    }
}

Daemon::~Daemon() {
    stop();
    // Members go in reverse order: the control loop, the pipeline (joined), the takes, the
    // camera (its destructor waits for a close still running).
    if (printer_) printer_->join();
    if (pipeline_) pipeline_->join();
    if (takes_) takes_->join();
    if (camera_) camera_->join();
    if (ltc_) ltc_->stop();
    if (timecode_) timecode_->stop();
}

std::int64_t Daemon::now() const {
    return options_.clock ? options_.clock() : monotonicNowNs();
}

CameraManager& Daemon::cameraManager() { return camera_->manager(); }

double Daemon::cameraFps() const { return camera_->fps(); }

std::shared_ptr<DropOldestQueue<FrameResult>> Daemon::addConsumer(const std::string& name,
                                                                  std::size_t capacity) {
    auto queue = std::make_shared<DropOldestQueue<FrameResult>>(capacity,
                                                                makeFrameResult(options_.config.layout));
    pipeline_->addConsumer({name, queue});
    return queue;
}

void Daemon::stop() {
    stopping_ = true;  // idempotent: every wake-up below is harmless twice
    control_->requestStop();
    camera_->requestStop();
    pipeline_->requestStop();
    frames_.close();
    takes_->requestStop();
    if (printer_) printer_->requestStop();
}

void Daemon::setPreviewWanted(bool wanted, double max_fps) { preview_->setWanted(wanted, max_fps); }

bool Daemon::takePreview(std::vector<std::uint8_t>& bytes, FrameView& view, FrameResult& result,
                         std::chrono::milliseconds timeout) {
    return preview_->take(bytes, view, result, timeout);
}

void Daemon::wakePreview() { preview_->wake(); }

// --- commands ----------------------------------------------------------------------------

void Daemon::calibrate(CalibrationAction action, CommandDone done) {
    if (stopping_) {
        done(stoppingResult());
        return;
    }
    pipeline_->calibrate(action, std::move(done));
}

void Daemon::startTake(const TakeRequest& request, CommandDone done) {
    takes_->startTake(request, std::move(done));
}

void Daemon::setSlate(const std::string& slate) { takes_->setSlate(slate); }

void Daemon::setTakeNumber(int take) { takes_->setTakeNumber(take); }

Timecode Daemon::timecodeNow() const { return timecode_->stamp(timecode_->monotonicNow()); }

void Daemon::startTake(const std::string& name, CommandDone done) {
    takes_->startTake(name, std::move(done));
}

void Daemon::stopTake(CommandDone done) { takes_->stopTake(std::move(done)); }

void Daemon::activateProfile(const std::string& name, CommandDone done) {
    control_->activateProfile(name, std::move(done));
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

std::vector<ProfileEntry> Daemon::profiles() const { return store_.list(); }

// --- status ------------------------------------------------------------------------------

DaemonStatus Daemon::status() const {
    DaemonStatus s;
    PipelineSnapshot p = pipeline_->snapshot();
    s.frames = p.frames;
    s.fps = p.fps;
    s.latest = std::move(p.latest);
    s.have_result = p.have_result;
    s.latest_arrival_ns = p.latest_arrival_ns;
    s.calibration = std::move(p.calibration);
    const ProfileInfo profile = profiles_->get();
    s.profile = profile.name;
    s.profile_path = profile.path;
    s.profile_warnings = profile.warnings;
    s.profile_error = profile.error;
    s.take = takes_->status();
    s.buttons = control_->buttonsText();
    s.usb_hotplug = camera_->hotplugText();
    s.camera = camera_->status();
    s.frames_replaced = frames_.replaced();
    s.consumers.push_back({"takes", takes_->pushed(), s.take.dropped});
    for (const Consumer& c : pipeline_->consumers()) {
        s.consumers.push_back({c.name, c.queue->pushed(), c.queue->dropped()});
    }
    s.state = boxState(s);
    // Calibrating step N blinks N times: the rest pose is step 1, group g is step g + 1.
    s.led = chooseLedState(s.camera.streaming, s.state == BoxState::Tracking, s.take.recording,
                           s.calibration.active ? s.calibration.step + 1 : 0, s.take.failed);
    s.uptime_ns = now() - start_ns_;
    s.timecode = timecode_->status(ltc_.get());
    return s;
}

// --- run ---------------------------------------------------------------------------------

int Daemon::run() {
    UniqueFd signal_fd;
    if (options_.handle_signals) {
        // Already blocked by the constructor (and again here, should run() be called from
        // another thread); they arrive only through the signalfd, in the control loop.
        const sigset_t mask = stopSignals();
        pthread_sigmask(SIG_BLOCK, &mask, nullptr);
        signal_fd.reset(::signalfd(-1, &mask, SFD_CLOEXEC | SFD_NONBLOCK));
        if (!signal_fd) throw Error(std::string("signalfd: ") + std::strerror(errno));
    }
    control_->openPanel(options_.panel_factory);
    timecode_->start();
    if (ltc_) {
        spdlog::info("timecode: LTC from ALSA device {} at {} Hz", config().timecode.ltc_device,
                     config().timecode.ltc_sample_rate);
        ltc_->start();
    }
    camera_->start();
    pipeline_->start(options_.notify_systemd, options_.max_frames);
    takes_->start();
    if (printer_) printer_->start();

    if (options_.notify_systemd) {
        sd_notify(0, "READY=1\nSTATUS=started, waiting for the camera");
    }
    const int exit_code = [&] {
        try {
            control_->run(signal_fd.get(), options_.notify_systemd, options_.record_at_start);
            return 0;
        } catch (const std::exception& e) {
            spdlog::error("control loop: {}", e.what());
            return 3;
        }
    }();

    if (options_.notify_systemd) sd_notify(0, "STOPPING=1");
    stop();
    camera_->join();
    pipeline_->join();
    takes_->join();  // the take is closed: its last frames written, the sidecar "complete"
    if (printer_) printer_->join();
    if (ltc_) ltc_->stop();
    timecode_->stop();
    // The camera is closed with a deadline: every take is closed and every profile saved by
    // now, and a driver (or libcamera under load) that takes seconds to stop must not hold the
    // box past systemd's stop timeout. If it is stuck, shutdownStuck() tells the caller to
    // exit without waiting; the kernel releases the device with the process.
    if (!camera_->closeWithin(std::chrono::milliseconds(1500))) {
        spdlog::warn("camera: still closing after 1.5 s; leaving it to the kernel");
        shutdown_stuck_ = true;
    }
    const DaemonStatus s = status();
    spdlog::info("stopped after {} frames ({} camera frames replaced, {} camera losses)", s.frames,
                 s.frames_replaced, s.camera.losses);
    return exit_code;
}

}  // namespace facebox
