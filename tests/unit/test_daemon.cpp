// The daemon in-process (firmware-app/daemon/daemon.hpp): a test camera showing synthetic footage
// frame by frame and a fake button panel pressed like a real one. Live calibration by
// buttons to a saved, active profile that is loaded again at the next start; takes by RECORD;
// a camera unplugged and plugged back; a stalled consumer that never slows the pipeline.
#include "firmware-app/daemon/daemon.hpp"
#include "../support/fake_button_panel.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <thread>

#include <nlohmann/json.hpp>

#include "../support/run_command.hpp"
#include "../support/tiny_fs.hpp"
#include "firmware-app/config/default_config.hpp"
#include "firmware-app/storage/profile_io.hpp"
#include "hal/synth/session.hpp"
#include "../support/test_camera.hpp"

namespace facebox {
namespace {

using namespace std::chrono_literals;
using testing::TempDir;

int lineCount(const std::string& path) {
    std::ifstream in(path);
    std::string line;
    int n = 0;
    while (std::getline(in, line)) ++n;
    return n;
}

template <class F>
bool waitFor(F&& pred, std::chrono::milliseconds timeout) {
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < end) {
        if (pred()) return true;
        std::this_thread::sleep_for(2ms);
    }
    return pred();
}

// A daemon on synthetic footage: the test picks which session frame the camera shows.
class Rig {
  public:
    explicit Rig(const std::string& name, double fps = 0.0, bool buttons = true)
        : dir_(name), config_(defaultConfig()) {
        config_.calibration.capture_frames = 5;
        config_.calibration.profile_dir = dir_ / "profiles";
        config_.recording.dir = dir_ / "takes";
        SynthOptions synth;
        synth.seed = 5;
        session_ = std::make_shared<SynthSession>(config_.layout, synth);
        fps_ = fps;
        buttons_ = buttons;
    }
    ~Rig() { stop(); }

    DaemonOptions options() {
        DaemonOptions o;
        o.config = config_;
        o.notify_systemd = false;
        o.handle_signals = false;
        TestCameraOptions cam;
        cam.width = 1280;
        cam.height = 720;
        cam.fps = fps_;
        auto session = session_;
        auto* index = &index_;
        cam.render = [session, index](std::uint64_t, std::span<std::uint8_t> dst) {
            session->render(index->load(), dst);
        };
        o.camera_factory = [this, cam] {
            auto c = std::make_unique<TestCamera>(cam);
            camera_ = c.get();
            return c;
        };
        if (buttons_) {
            o.panel_factory = [this](std::string&) {
                auto p =
                    std::make_unique<FakeButtonPanel>(buttonTiming(GpioConfig{}), monotonicNowNs());
                panel_ = p.get();
                return std::unique_ptr<ButtonPanel>(std::move(p));
            };
        } else {
            o.panel_factory = [](std::string& warning) {
                warning = "test: no panel";
                return std::unique_ptr<ButtonPanel>();
            };
        }
        return o;
    }

    void start(DaemonOptions o, const std::function<void(Daemon&)>& prepare = {}) {
        daemon_ = std::make_unique<Daemon>(std::move(o));
        if (prepare) prepare(*daemon_);
        thread_ = std::thread([this] { exit_code_ = daemon_->run(); });
        ASSERT_TRUE(waitFor([&] { return daemon_->status().camera.streaming; }, 5s));
    }
    void start() { start(options()); }

    void stop() {
        if (daemon_) daemon_->stop();
        if (thread_.joinable()) thread_.join();
    }

    void show(int frame) { index_ = frame; }
    // One frame at a time, each processed before the next (the mailbox is latest-wins).
    void feed(int n) {
        for (int i = 0; i < n; ++i) {
            const std::uint64_t before = daemon_->status().frames;
            camera_->queueFrames(1);
            ASSERT_TRUE(waitFor([&] { return daemon_->status().frames > before; }, 3s))
                << "frame not processed";
        }
    }
    void press(Button b, std::chrono::milliseconds hold = 80ms) {
        // Contact bounce on the way down: three flips within 3 ms.
        std::int64_t t = monotonicNowNs();
        panel_->injectPress(b, t);
        panel_->injectRelease(b, t + 1'000'000);
        panel_->injectPress(b, t + 3'000'000);
        std::this_thread::sleep_for(hold);
        panel_->injectRelease(b, monotonicNowNs());
        // A finger is off the button for longer than the debounce time before pressing again
        // (a release followed by a press within 30 ms is contact bounce, not two presses).
        std::this_thread::sleep_for(60ms);
    }

    Daemon& daemon() { return *daemon_; }
    TestCamera& camera() { return *camera_; }
    SynthSession& session() { return *session_; }
    Config& config() { return config_; }
    const TempDir& dir() const { return dir_; }
    [[nodiscard]] int exitCode() const { return exit_code_; }

  private:
    TempDir dir_;
    Config config_;
    std::shared_ptr<SynthSession> session_;
    std::atomic<int> index_{0};
    double fps_ = 0.0;
    bool buttons_ = true;
    TestCamera* camera_ = nullptr;
    FakeButtonPanel* panel_ = nullptr;
    std::unique_ptr<Daemon> daemon_;
    std::thread thread_;
    int exit_code_ = -1;
};

int holdFrame(const FrameRange& r) {
    return (r.first + r.last) / 2;
}

// Runs a whole live calibration by buttons; returns false (with a failure) if a step stuck.
void calibrateByButtons(Rig& rig) {
    const SynthSchedule& schedule = rig.session().schedule();
    const int capture = rig.config().calibration.capture_frames;
    Daemon& d = rig.daemon();
    rig.show(holdFrame(schedule.rest));
    rig.feed(3);
    rig.press(Button::Rest);
    ASSERT_TRUE(waitFor([&] { return d.status().calibration.capturing; }, 2s));
    rig.feed(capture + 1);
    ASSERT_TRUE(waitFor(
        [&] {
            const auto s = d.status().calibration;
            return s.step == 1 && !s.capturing;
        },
        2s))
        << d.status().calibration.last_error;
    EXPECT_EQ(d.status().state, BoxState::Calibrating);
    EXPECT_EQ(d.status().led, LedState::Calibrating);
    const int groups = static_cast<int>(rig.config().layout.groups.size());
    for (int g = 0; g < groups; ++g) {
        rig.show(holdFrame(schedule.groups[g]));
        rig.feed(2);
        EXPECT_EQ(d.status().calibration.group, rig.config().layout.groups[g].name);
        rig.press(Button::Pose);
        ASSERT_TRUE(waitFor([&] { return d.status().calibration.capturing; }, 2s)) << "group " << g;
        rig.feed(capture + 1);
        ASSERT_TRUE(waitFor(
            [&] {
                const auto s = d.status().calibration;
                return !s.capturing && (s.step == g + 2 || !s.active);
            },
            2s))
            << "group " << g << ": " << d.status().calibration.last_error;
    }
    // With [[eye]]s, the seven eye steps follow the groups.
    for (std::size_t k = 0; k < schedule.eye_steps.size(); ++k) {
        const int step = groups + 1 + static_cast<int>(k);
        rig.show(holdFrame(schedule.eye_steps[k]));
        rig.feed(2);
        EXPECT_EQ(d.status().calibration.group, eyeStepName(static_cast<EyeStep>(k)));
        rig.press(Button::Pose);
        ASSERT_TRUE(waitFor([&] { return d.status().calibration.capturing; }, 2s)) << "eye step " << k;
        rig.feed(capture + 1);
        ASSERT_TRUE(waitFor(
            [&] {
                const auto s = d.status().calibration;
                return !s.capturing && (s.step == step + 1 || !s.active);
            },
            2s))
            << "eye step " << k << ": " << d.status().calibration.last_error;
    }
    ASSERT_TRUE(waitFor([&] { return !d.status().profile_path.empty(); }, 3s))
        << d.status().profile_error;
}

TEST(Daemon, LiveCalibrationByButtonsSavesAnActiveProfileLoadedAtTheNextStart) {
    Rig rig("daemon_calib");
    rig.start();
    EXPECT_TRUE(rig.daemon().status().profile.empty()) << "starts uncalibrated";
    calibrateByButtons(rig);
    const DaemonStatus s = rig.daemon().status();
    EXPECT_FALSE(s.calibration.active);
    EXPECT_TRUE(s.profile_error.empty()) << s.profile_error;
    ASSERT_TRUE(std::filesystem::exists(s.profile_path));
    ProfileStore store(rig.config().calibration.profile_dir);
    ASSERT_TRUE(store.activePath());
    EXPECT_EQ(*store.activePath(), s.profile_path);
    EXPECT_EQ(loadProfile(s.profile_path).name, s.profile);
    // The eyes were calibrated with the rest and the eye steps, and saved with the profile.
    const Profile saved = loadProfile(s.profile_path);
    ASSERT_EQ(saved.eyes.size(), rig.config().layout.eyes.size());
    for (const EyeProfile& e : saved.eyes) {
        EXPECT_GT(e.rest.frames, 0);
        EXPECT_GT(e.rest.found, 0.9F);
        for (const EyeSample& step : e.steps) EXPECT_GT(step.frames, 0);
        // Looking left (the actor's) moved the pupil toward the picture's +x.
        EXPECT_GT(e.steps[0].pupil.x - e.rest.pupil.x, 5.0F);
    }

    // Active at once: a performance frame solves close to its true weights.
    const int frame = rig.session().schedule().performance_start + 200;
    rig.show(frame);
    rig.feed(6);  // let the smoother settle on the frame
    const DaemonStatus solved = rig.daemon().status();
    EXPECT_TRUE(solved.latest.solved);
    std::vector<float> truth(rig.config().layout.blendshapes.size());
    std::vector<Vec2> markers(rig.config().layout.markers.size());
    rig.session().truth(frame, truth, markers);
    double se = 0.0;
    for (std::size_t j = 0; j < truth.size(); ++j) {
        se += std::pow(solved.latest.weights[j] - truth[j], 2.0);
    }
    EXPECT_LT(std::sqrt(se / static_cast<double>(truth.size())), 0.05);
    rig.stop();
    EXPECT_EQ(rig.exitCode(), 0);

    // The next start loads it from profile_dir.
    Daemon again(rig.options());
    EXPECT_EQ(again.status().profile, s.profile);
    EXPECT_EQ(again.status().profile_path, s.profile_path);
}

TEST(Daemon, ButtonsHoldPoseToGoBackAndHoldRestToAbandon) {
    Rig rig("daemon_back");
    rig.start();
    const SynthSchedule& schedule = rig.session().schedule();
    Daemon& d = rig.daemon();
    rig.show(holdFrame(schedule.rest));
    rig.feed(2);
    rig.press(Button::Rest);
    ASSERT_TRUE(waitFor([&] { return d.status().calibration.capturing; }, 2s));
    rig.feed(6);
    rig.show(holdFrame(schedule.groups[0]));
    rig.press(Button::Pose);
    ASSERT_TRUE(waitFor([&] { return d.status().calibration.capturing; }, 2s));
    rig.feed(6);
    ASSERT_TRUE(waitFor([&] { return d.status().calibration.step == 2; }, 2s));
    rig.press(Button::Pose, 2200ms);  // hold 2 s: back to the previous group
    ASSERT_TRUE(waitFor([&] { return d.status().calibration.step == 1; }, 2s));
    rig.press(Button::Rest, 3200ms);  // hold 3 s: abandon
    ASSERT_TRUE(waitFor([&] { return !d.status().calibration.active; }, 2s));
    EXPECT_TRUE(d.status().profile.empty());
    EXPECT_FALSE(std::filesystem::exists(rig.config().calibration.profile_dir + "/active"));
}

TEST(Daemon, CommandsAreAnsweredAndRefusalsExplained) {
    Rig rig("daemon_cmds", 0.0, false);
    rig.start();
    // Each answer has a kind the caller acts on (HTTP maps it to a status), and a message.
    auto refused = rig.daemon().calibrate(CalibrationAction::Pose);
    ASSERT_EQ(refused.wait_for(2s), std::future_status::ready);
    const CommandResult r1 = refused.get();
    EXPECT_EQ(r1.error, CommandError::Refused);
    EXPECT_NE(r1.message.find("press REST first"), std::string::npos);
    auto ok = rig.daemon().calibrate(CalibrationAction::Rest);
    ASSERT_EQ(ok.wait_for(2s), std::future_status::ready);
    EXPECT_TRUE(ok.get().ok());
    auto not_recording = rig.daemon().stopTake();
    ASSERT_EQ(not_recording.wait_for(2s), std::future_status::ready);
    const CommandResult r2 = not_recording.get();
    EXPECT_EQ(r2.error, CommandError::Refused);
    EXPECT_EQ(r2.message, "not recording");
    auto no_profile = rig.daemon().activateProfile("nobody");
    ASSERT_EQ(no_profile.wait_for(2s), std::future_status::ready);
    const CommandResult r3 = no_profile.get();
    EXPECT_EQ(r3.error, CommandError::NotFound);
    EXPECT_NE(r3.message.find("no profile"), std::string::npos);
    EXPECT_NE(rig.daemon().status().buttons.find("test: no panel"), std::string::npos);
}

TEST(Daemon, RecordButtonRecordsATakeOfEveryFrame) {
    Rig rig("daemon_take");
    rig.start();
    rig.show(rig.session().schedule().performance_start);
    rig.feed(2);
    rig.press(Button::Record);
    ASSERT_TRUE(waitFor([&] { return rig.daemon().status().take.recording; }, 2s))
        << rig.daemon().status().take.last_error;
    EXPECT_EQ(rig.daemon().status().led, LedState::Recording);
    for (int i = 0; i < 12; ++i) {
        rig.show(rig.session().schedule().performance_start + i);
        rig.feed(1);
    }
    rig.press(Button::Record);
    ASSERT_TRUE(waitFor([&] { return !rig.daemon().status().take.recording; }, 2s));
    const TakeInfo take = rig.daemon().status().take.current;
    EXPECT_EQ(take.state, "complete");
    EXPECT_EQ(take.frames, 12);
    EXPECT_EQ(lineCount(take.path + "/weights.csv"), 13);
    EXPECT_EQ(lineCount(take.path + "/markers.csv"), 13);
    const auto takes = listTakes(rig.config().recording.dir);
    ASSERT_EQ(takes.size(), 1U);
    EXPECT_EQ(takes[0].frames, 12);
}

TEST(Daemon, StopClosesARunningTake) {
    Rig rig("daemon_take_stop", 0.0, false);
    DaemonOptions o = rig.options();
    o.record_at_start = "opening night";
    rig.start(std::move(o));
    ASSERT_TRUE(waitFor([&] { return rig.daemon().status().take.recording; }, 3s));
    rig.feed(5);
    rig.stop();
    const auto takes = listTakes(rig.config().recording.dir);
    ASSERT_EQ(takes.size(), 1U);
    EXPECT_EQ(takes[0].state, "complete");
    EXPECT_EQ(takes[0].name, "opening night");
    EXPECT_EQ(takes[0].frames, 5);
}

std::string sidecar_state(const std::string& take) {
    std::ifstream in(take + "/take.json");
    const auto j = nlohmann::json::parse(in, nullptr, false);
    return j.is_object() ? j.value("state", "") : "";
}

// Every row of a CSV has as many fields as its header.
void expectWholeRows(const std::string& path) {
    std::ifstream in(path);
    std::string header, line;
    ASSERT_TRUE(std::getline(in, header)) << path << ": no header";
    const auto fields = std::count(header.begin(), header.end(), ',');
    int n = 0;
    while (std::getline(in, line)) {
        EXPECT_EQ(std::count(line.begin(), line.end(), ','), fields) << path << " row " << n;
        ++n;
    }
}

// Issue 10: a take on a disk that fills up used to throw out of the take thread (abort,
// exit 134). Now the take stops as failed, the box keeps solving and streaming.
TEST(Daemon, AFullDiskFailsTheTakeCleanlyAndTheWeightsKeepFlowing) {
    Rig rig("daemon_full_disk", 0.0, false);
    testing::TinyTmpfs disk(rig.config().recording.dir, 96);
    if (!disk.error().empty()) GTEST_SKIP() << disk.error();
    rig.config().recording.min_free_mb = 0;  // no early stop: the disk really fills
    rig.start();
    rig.show(rig.session().schedule().performance_start);
    auto started = rig.daemon().startTake("full");
    ASSERT_TRUE(started.get().ok());
    Daemon& d = rig.daemon();
    // About 1 kB a frame: 96 kB are full after some 90 frames.
    for (int i = 0; i < 400 && d.status().take.recording; ++i) {
        rig.show(rig.session().schedule().performance_start + i % 100);
        rig.feed(1);
    }
    ASSERT_TRUE(waitFor([&] { return !d.status().take.recording; }, 3s)) << "the disk never filled";
    DaemonStatus s = d.status();
    EXPECT_EQ(s.take.current.state, "failed");
    EXPECT_TRUE(s.take.failed);
    EXPECT_NE(s.take.last_error.find("No space left on device"), std::string::npos) << s.take.last_error;
    EXPECT_NE(s.take.current.error.find("No space left on device"), std::string::npos);
    EXPECT_GT(s.take.current.frames, 20);
    // The box goes on: frames are solved and published after the failure.
    const std::uint64_t frames = s.frames;
    rig.feed(5);
    EXPECT_GE(d.status().frames, frames + 5);
    EXPECT_EQ(d.status().led, LedState::TakeFailed) << "the LED says so until the next take";
    // What is on the disk is whole rows, and the same number in both files.
    expectWholeRows(s.take.current.path + "/weights.csv");
    expectWholeRows(s.take.current.path + "/markers.csv");
    EXPECT_EQ(lineCount(s.take.current.path + "/weights.csv"),
              lineCount(s.take.current.path + "/markers.csv"));
    // A new take on the full disk is refused with the reason, not a crash.
    const CommandResult again = d.startTake("again").get();
    EXPECT_EQ(again.error, CommandError::NoSpace) << again.message;
    EXPECT_FALSE(d.status().take.recording);
    rig.stop();
    EXPECT_EQ(rig.exitCode(), 0);
    // Whatever the sidecar could say on the full disk, once there is room again the next start
    // finds a usable take.
    ASSERT_TRUE(disk.resize(512));
    const auto recovered = recoverTakes(rig.config().recording.dir);
    for (const TakeInfo& t : listTakes(rig.config().recording.dir)) {
        if (t.id != s.take.current.id) continue;
        EXPECT_TRUE(t.state == "failed" || t.state == "recovered") << t.state;
        EXPECT_EQ(t.frames, lineCount(t.path + "/weights.csv") - 1);
    }
}

// recording.min_free_mb: a take does not start on a nearly full disk, and one running stops
// (cleanly, as failed) when free space falls below half the threshold.
TEST(Daemon, ATakeIsRefusedOnANearlyFullDiskAndStoppedBeforeItFills) {
    Rig rig("daemon_low_disk", 0.0, false);
    testing::TinyTmpfs disk(rig.config().recording.dir, 4096);
    if (!disk.error().empty()) GTEST_SKIP() << disk.error();
    rig.config().recording.min_free_mb = 2;
    rig.start();
    Daemon& d = rig.daemon();
    rig.show(rig.session().schedule().performance_start);
    ASSERT_TRUE(d.startTake("low").get().ok());
    rig.feed(10);
    testing::fillUntil(rig.config().recording.dir, 700);  // under 1 MB (half of 2) free
    const auto end = std::chrono::steady_clock::now() + 5s;
    while (d.status().take.recording && std::chrono::steady_clock::now() < end) rig.feed(1);
    ASSERT_FALSE(d.status().take.recording) << "still recording with 700 kB free";
    const DaemonStatus s = d.status();
    EXPECT_EQ(s.take.current.state, "failed");
    EXPECT_NE(s.take.current.error.find("disk nearly full"), std::string::npos) << s.take.current.error;
    EXPECT_EQ(sidecar_state(s.take.current.path), "failed") << "there was room to say so";
    expectWholeRows(s.take.current.path + "/weights.csv");
    EXPECT_EQ(d.status().led, LedState::TakeFailed);

    const CommandResult refused = d.startTake("refused").get();
    EXPECT_EQ(refused.error, CommandError::NoSpace);
    EXPECT_NE(refused.message.find("MB free"), std::string::npos) << refused.message;
    EXPECT_NE(refused.message.find("recording.min_free_mb = 2"), std::string::npos) << refused.message;
    EXPECT_EQ(d.status().take.last_error, refused.message);

    std::filesystem::remove(rig.config().recording.dir + "/filler");
    ASSERT_TRUE(d.startTake("room again").get().ok());
    EXPECT_FALSE(d.status().take.failed);
    EXPECT_EQ(d.status().led, LedState::Recording);
    rig.stop();
    EXPECT_EQ(rig.exitCode(), 0);
}

TEST(Daemon, AReadOnlyRecordingDiskRefusesTheTakeWithTheReason) {
    Rig rig("daemon_ro_disk", 0.0, false);
    testing::TinyTmpfs disk(rig.config().recording.dir, 1024, true);
    if (!disk.error().empty()) GTEST_SKIP() << disk.error();
    rig.start();
    const CommandResult answer = rig.daemon().startTake("ro").get();
    EXPECT_EQ(answer.error, CommandError::NoSpace);
    EXPECT_NE(answer.message.find("read-only"), std::string::npos) << answer.message;
    EXPECT_EQ(rig.daemon().status().take.last_error, answer.message);
    EXPECT_FALSE(rig.daemon().status().take.recording);
    rig.feed(3);  // and the box goes on
    rig.stop();
    EXPECT_EQ(rig.exitCode(), 0);
}

TEST(Daemon, KeepsRunningThroughAnUnplugAndStreamsAgainAfterReplug) {
    Rig rig("daemon_replug", 30.0, false);
    rig.start();
    Daemon& d = rig.daemon();
    for (int round = 0; round < 2; ++round) {
        const std::uint64_t before = d.status().frames;
        ASSERT_TRUE(waitFor([&] { return d.status().frames > before + 5; }, 3s));
        rig.camera().unplug();
        ASSERT_TRUE(waitFor([&] { return d.status().state == BoxState::NoCamera; }, 3s));
        EXPECT_EQ(d.status().led, LedState::NoCamera);
        const std::uint64_t during = d.status().frames;
        std::this_thread::sleep_for(300ms);
        EXPECT_LE(d.status().frames, during + 1) << "no frames without a camera";
        const auto t0 = std::chrono::steady_clock::now();
        rig.camera().replug();
        ASSERT_TRUE(waitFor([&] { return d.status().camera.streaming; }, 3s));
        EXPECT_LT(std::chrono::steady_clock::now() - t0, 2s) << "resumes within 2 s";
        const std::uint64_t after = d.status().frames;
        ASSERT_TRUE(waitFor([&] { return d.status().frames > after + 5; }, 3s));
    }
    EXPECT_EQ(d.status().camera.losses, 2U);
}

TEST(Daemon, AStalledConsumerDropsItsOldestFramesAndNeverSlowsThePipeline) {
    Rig rig("daemon_stall", 0.0, false);
    std::shared_ptr<DropOldestQueue<FrameResult>> stalled;  // never read
    std::shared_ptr<DropOldestQueue<FrameResult>> reader;
    rig.start(rig.options(), [&](Daemon& d) {
        stalled = d.addConsumer("stalled", 4);
        reader = d.addConsumer("reader", 64);
    });
    rig.feed(20);
    EXPECT_EQ(rig.daemon().status().frames, 20U);
    EXPECT_EQ(stalled->pushed(), 20U);
    EXPECT_EQ(stalled->dropped(), 16U);
    EXPECT_EQ(reader->dropped(), 0U);
    FrameResult r = makeFrameResult(rig.config().layout);
    ASSERT_TRUE(stalled->pop(r, 0ms));
    EXPECT_EQ(r.frame, 16U) << "the oldest were dropped, the newest four kept";
    bool listed = false;
    for (const ConsumerStatus& c : rig.daemon().status().consumers) {
        if (c.name == "stalled") {
            listed = true;
            EXPECT_EQ(c.dropped, 16U);
        }
    }
    EXPECT_TRUE(listed);
}

// Every frame carries its timecode (issue 14): the capture timestamp at the local time of day,
// at [timecode] rate, in the status and in what every consumer gets.
TEST(Daemon, EveryFrameIsStampedWithItsTimecode) {
    Rig rig("daemon_timecode", 0.0, false);
    DaemonOptions o = rig.options();
    o.config.timecode.rate = 25;
    std::shared_ptr<DropOldestQueue<FrameResult>> queue;
    rig.start(std::move(o), [&](Daemon& d) { queue = d.addConsumer("test", 8); });
    rig.feed(5);
    const DaemonStatus s = rig.daemon().status();
    // The expected timecode, from the real clocks now (the frame is milliseconds old).
    timespec real{};
    clock_gettime(CLOCK_REALTIME, &real);
    const std::int64_t mono = monotonicNowNs();
    tm local{};
    localtime_r(&real.tv_sec, &local);
    const std::int64_t tod_now = ((local.tm_hour * 60LL + local.tm_min) * 60 + local.tm_sec) *
                                     1'000'000'000LL + real.tv_nsec;
    const std::int64_t expected = tod_now - (mono - s.latest.timestamp_ns);
    EXPECT_EQ(s.latest.timecode.rate, 25);
    EXPECT_LT(std::abs(wrapDayDifferenceNs(nsOfDay(s.latest.timecode) - expected)), 2'000'000)
        << formatTimecodeMillis(s.latest.timecode);
    EXPECT_EQ(s.timecode.source, "clock");
    EXPECT_EQ(s.timecode.rate, 25);
    FrameResult r = makeFrameResult(rig.daemon().config().layout);
    int taken = 0;
    while (queue->pop(r, 0ms)) {
        ++taken;
        EXPECT_EQ(r.timecode.rate, 25);
        const std::int64_t e = tod_now - (mono - r.timestamp_ns);
        EXPECT_LT(std::abs(wrapDayDifferenceNs(nsOfDay(r.timecode) - e)), 2'000'000)
            << formatTimecodeMillis(r.timecode);
    }
    EXPECT_GT(taken, 0);
    rig.stop();
}

TEST(Daemon, MaxFramesStopsByItself) {
    Rig rig("daemon_max", 200.0, false);
    DaemonOptions o = rig.options();
    o.max_frames = 20;
    Daemon d(std::move(o));
    const auto t0 = std::chrono::steady_clock::now();
    EXPECT_EQ(d.run(), 0);
    EXPECT_LT(std::chrono::steady_clock::now() - t0, 10s);
    EXPECT_GE(d.status().frames, 20U);
}

}  // namespace
}  // namespace facebox
