// The take recorder (see take_recorder.hpp).
#include "firmware-app/daemon/take_recorder.hpp"

#include <thread>

#include <filesystem>

#include <pthread.h>
#include <spdlog/spdlog.h>

#include <optional>

#include "firmware-app/storage/io_error.hpp"

namespace facebox {
namespace {

constexpr std::size_t kTakeQueueFrames = 120;  // 4 s at 30 fps: a slow SD card's stall

CommandResult stoppingResult() {
    return CommandResult::failed(CommandError::Unavailable, "the daemon is stopping");
}

}  // namespace

TakeRecorder::TakeRecorder(const Config& config, std::string config_hash, std::function<Meta()> meta)
    : config_(config),
      config_hash_(std::move(config_hash)),
      meta_(std::move(meta)),
      queue_(std::make_shared<DropOldestQueue<FrameResult>>(kTakeQueueFrames,
                                                            makeFrameResult(config.layout))) {
    status_.slate = config.recording.slate;
}

TakeRecorder::~TakeRecorder() {
    requestStop();
    join();
}

void TakeRecorder::recover() {
    std::vector<TakeInfo> recovered;
    try {
        recovered = recoverTakes(config_.recording.dir, &config_.layout, config_hash_);
    } catch (const std::exception& e) {
        spdlog::warn("takes: cannot check {} for interrupted takes: {}", config_.recording.dir,
                     e.what());
    }
    for (const TakeInfo& t : recovered) {
        spdlog::warn("takes: {} was cut off (crash or power cut); recovered {} frames, {:.1f} s",
                     t.id, t.frames, t.duration_s);
    }
    std::lock_guard lock(status_mutex_);
    status_.recovered = std::move(recovered);
}

void TakeRecorder::start() {
    thread_ = std::thread([this] {
        pthread_setname_np(pthread_self(), "fb-takes");
        loop();
    });
}

void TakeRecorder::requestStop() {
    {
        std::lock_guard lock(mutex_);
        stopping_ = true;
    }
    wake_.notify_all();
}

void TakeRecorder::join() {
    if (thread_.joinable()) thread_.join();
}

void TakeRecorder::startTake(const std::string& name, CommandDone done) {
    startTake(TakeRequest{name, {}, -1}, std::move(done));
}

void TakeRecorder::startTake(TakeRequest request, CommandDone done) {
    {
        std::lock_guard lock(mutex_);
        commands_.push_back(Command{true, std::move(request), std::move(done)});
    }
    wake_.notify_all();
}

void TakeRecorder::setSlate(const std::string& slate) {
    std::lock_guard lock(status_mutex_);
    if (!slate.empty()) status_.slate = slate;
}

void TakeRecorder::setTakeNumber(int take) {
    std::lock_guard lock(status_mutex_);
    if (take >= 0) status_.next_take = take;
}

void TakeRecorder::stopTake(CommandDone done) {
    {
        std::lock_guard lock(mutex_);
        commands_.push_back(Command{false, {}, std::move(done)});
    }
    wake_.notify_all();
}

TakeStatus TakeRecorder::status() const {
    std::lock_guard lock(status_mutex_);
    TakeStatus s = status_;
    s.dropped = queue_->dropped();
    return s;
}

void TakeRecorder::loop() {
    const Config& config = config_;
    std::optional<TakeWriter> take;
    FrameResult frame = makeFrameResult(config.layout);
    std::vector<Command> commands;
    const std::int64_t min_free = config.recording.min_free_mb * 1024 * 1024;

    auto publish = [&](const TakeInfo& info, bool recording) {
        std::lock_guard lock(status_mutex_);
        status_.recording = recording;
        status_.current = info;
    };
    // The reference video: opened with the take, closed before its sidecar is written.
    std::unique_ptr<ReferenceVideo> video;
    auto closeVideo = [&] {
        if (!video) return;
        video_.store(nullptr);
        while (video_users_.load() != 0) std::this_thread::yield();
        const ReferenceVideoStats vs = video->close();
        if (vs.failed) spdlog::error("take video failed: {}", vs.error);
        if (take) {
            take->setVideo(std::filesystem::path(video_path_).filename().string(),
                           static_cast<std::int64_t>(vs.written),
                           static_cast<std::int64_t>(vs.dropped));
        }
        video.reset();
    };
    auto openVideo = [&] {
        if (!config.recording.video || !take) return;
        const int w = frame_width_.load(), h = frame_height_.load();
        if (w <= 0 || h <= 0) {
            spdlog::warn("take video: no camera frame yet; the take has no video");
            return;
        }
        const TakeInfo& info = take->info();
        ReferenceVideoOptions o;
        o.path = (std::filesystem::path(info.path) /
                  (std::filesystem::path(info.livelink_csv.empty()
                                             ? liveLinkCsvName(info.slate, info.take_number,
                                                               info.subject)
                                             : info.livelink_csv)
                       .replace_extension(".mov")))
                     .string();
        o.format = static_cast<PixelFormat>(frame_format_.load());
        o.width = w;
        o.height = h;
        o.out_width = std::min(config.recording.video_width, w - w % 2);
        const Meta m = meta_ ? meta_() : Meta{};
        o.fps = m.fps > 0 ? m.fps : config.camera.fps;
        o.start.rate = config.timecode.rate;
        o.start_from_first_frame = true;  // the timecode of the take's first row
        o.quality = config.recording.video_quality;
        try {
            video = std::make_unique<ReferenceVideo>(o);
            video_path_ = o.path;
            take->setVideo(std::filesystem::path(o.path).filename().string(), 0, 0);
            video_.store(video.get());
        } catch (const std::exception& e) {
            spdlog::error("take video: cannot record one: {}", e.what());
            video.reset();
        }
    };
    // A write that failed (full or read-only disk, a card pulled): the take stops as "failed"
    // with the reason, the weights keep streaming, nothing escapes the thread.
    auto failTake = [&](const std::string& why) {
        if (!take) return;
        recording_ = false;
        closeVideo();
        take->fail(why);
        const TakeInfo info = take->info();
        take.reset();
        spdlog::error("take {} failed after {} frames ({:.1f} s): {}", info.id, info.frames,
                      info.duration_s, why);
        std::lock_guard lock(status_mutex_);
        status_.recording = false;
        status_.current = info;
        status_.failed = true;
        status_.last_error = "take " + info.id + " failed: " + why;
    };
    auto closeTake = [&] {
        if (!take) return;
        closeVideo();
        try {
            // Frames published before the stop still belong to the take.
            while (queue_->pop(frame, std::chrono::milliseconds(0))) take->add(frame);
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
    auto startTake = [&](const TakeRequest& request) -> CommandResult {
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
            status_.last_error = why;
            return CommandResult::failed(CommandError::NoSpace, why);
        }
        const Meta m = meta_ ? meta_() : Meta{};
        TakeMeta meta;
        {
            std::lock_guard lock(status_mutex_);
            if (!request.slate.empty()) status_.slate = request.slate;
            if (request.take >= 0) status_.next_take = request.take;
            meta.slate = status_.slate;
            meta.take_number = status_.next_take;
        }
        meta.name = !request.name.empty()
                        ? request.name
                        : meta.slate + "_" + std::to_string(meta.take_number);
        meta.subject = m.subject.empty() ? std::string("facebox") : m.subject;
        meta.livelink_csv = config.recording.livelink_csv;
        meta.config_hash = config_hash_;
        meta.camera = m.camera;
        meta.fps = m.fps > 0 ? m.fps : config.camera.fps;
        meta.profile = m.profile;
        try {
            take.emplace(config.recording.dir, config.layout, meta);
        } catch (const std::exception& e) {
            take.reset();
            spdlog::error("take: cannot start: {}", e.what());
            std::lock_guard lock(status_mutex_);
            status_.last_error = e.what();
            const auto* io = dynamic_cast<const IoError*>(&e);
            return CommandResult::failed(io != nullptr && io->noSpace() ? CommandError::NoSpace
                                                                         : CommandError::Internal,
                                         e.what());
        }
        openVideo();  // before recording_: the video gets the take's first frame
        recording_ = true;
        spdlog::info("take {} recording into {}", take->info().id, take->info().path);
        std::lock_guard lock(status_mutex_);
        status_.recording = true;
        status_.current = take->info();
        status_.last_error.clear();
        status_.failed = false;
        status_.next_take = meta.take_number + 1;
        return CommandResult::done();
    };

    while (true) {
        {
            std::lock_guard lock(mutex_);
            commands.swap(commands_);
        }
        for (Command& c : commands) {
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
            c.done(startTake(c.request));
        }
        commands.clear();
        if (stopping_) break;

        if (take) {
            // Rows as frames arrive; fdatasync at least every 0.5 s (power-cut bound). The
            // queue wakes this thread for each result; 100 ms at most, for commands and syncs.
            try {
                if (queue_->pop(frame, std::chrono::milliseconds(100))) take->add(frame);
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
            std::unique_lock lock(mutex_);
            wake_.wait(lock, [&] { return !commands_.empty() || stopping_.load(); });
        }
    }
    recording_ = false;
    closeTake();
    std::lock_guard lock(mutex_);
    for (Command& c : commands_) c.done(stoppingResult());
    commands_.clear();
}

}  // namespace facebox
