// Takes, one job: record every published result of a take into its files (storage/takes:
// CSV rows, fdatasync every 0.5 s, the sidecar) on a thread of its own ("fb-takes"), so a slow
// SD card never stalls the pipeline: the pipeline pushes into a 120-result drop-oldest queue
// (4 s at 30 fps) only while a take records. A write that fails (a full or read-only disk)
// stops the take as "failed" with the reason, and the box goes on; recording.min_free_mb
// refuses a take on a nearly full disk and stops one at half of it. Commands (start, stop)
// are answered by this thread once the files exist (or could not be made).
#pragma once

#include <atomic>
#include <condition_variable>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "firmware-app/daemon/channels.hpp"
#include "firmware-app/daemon/command_result.hpp"
#include "firmware-app/config/config.hpp"
#include "firmware-app/storage/reference_video.hpp"
#include "firmware-app/storage/takes.hpp"
#include "pipeline/pipeline.hpp"

namespace facebox {

// A take as status shows it.
struct TakeStatus {
    bool recording = false;
    TakeInfo current;                 // the take recording, or the last one (state, error)
    std::string last_error;           // why the last start failed, or why the last take failed
    bool failed = false;              // the last take failed (LED) until the next one starts
    std::vector<TakeInfo> recovered;  // closed at start after a crash
    std::uint64_t dropped = 0;        // frames the take queue dropped (a disk too slow)
    std::string slate;                // the next take's slate and number (docs/STAGE.md)
    int next_take = 1;
};

// What a take is started with. Empty slate: the current one; take < 0: the next number. A
// start with a slate or a number makes them current (Live Link Face's /RecordStart slate take);
// after each take that started, the next number is one more.
struct TakeRequest {
    std::string name;   // the operator's name (the take directory's suffix); "" = slate_take
    std::string slate;
    int take = -1;
};

class TakeRecorder {
  public:
    struct Meta {
        std::string camera;
        double fps = 0.0;
        std::string profile;
        std::string subject;  // the box name: the Live Link Face CSV's subject
    };
    // `meta` tells, when a take starts, what the sidecar should name (camera, profile).
    TakeRecorder(const Config& config, std::string config_hash, std::function<Meta()> meta);
    ~TakeRecorder();
    TakeRecorder(const TakeRecorder&) = delete;
    TakeRecorder& operator=(const TakeRecorder&) = delete;

    // Closes takes a crash or power cut left open (before anything records).
    void recover();

    void start();
    // Thread-safe: results still queued are written, the take is closed, the thread ends.
    void requestStop();
    void join();

    // Thread-safe commands; `done` is called by the take thread.
    void startTake(const std::string& name, CommandDone done);
    void startTake(TakeRequest request, CommandDone done);
    void stopTake(CommandDone done);
    // Thread-safe: the slate and the next take number (Live Link Face's /Slate, /Take).
    void setSlate(const std::string& slate);
    void setTakeNumber(int take);

    // Pipeline thread, per frame, while the camera buffer is still held: whether the frame
    // belongs to a take (the answer goes to push(), so the CSV rows and the video's frames are
    // the same frames); the picture is offered to the take's reference video
    // ([recording] video; storage/reference_video: a copy into a preallocated slot or a
    // counted drop, never a wait). Also notes the frame's format and size, which the next
    // take's video is opened with.
    bool captureFrame(const FrameView& frame, const FrameResult& result) {
        frame_format_.store(static_cast<int>(frame.format), std::memory_order_relaxed);
        frame_width_.store(frame.width, std::memory_order_relaxed);
        frame_height_.store(frame.height, std::memory_order_relaxed);
        if (!recording_.load(std::memory_order_acquire)) return false;
        // Sequentially consistent with the take thread's "video_ = nullptr, then wait for
        // video_users_ == 0": either it sees this offer running, or this sees no video.
        video_users_.fetch_add(1);
        if (ReferenceVideo* video = video_.load()) {
            video->offer(frame, result.timestamp_ns, result.timecode);
        }
        video_users_.fetch_sub(1);
        return true;
    }
    // Pipeline thread, per result: queued when captureFrame() said it belongs to a take.
    void push(const FrameResult& result, bool recording) {
        if (recording) queue_->push(result);
    }
    [[nodiscard]] bool recording() const { return recording_.load(); }
    [[nodiscard]] TakeStatus status() const;
    [[nodiscard]] std::uint64_t pushed() const { return queue_->pushed(); }

  private:
    struct Command {
        bool start = true;
        TakeRequest request;
        CommandDone done;
    };
    void loop();

    const Config& config_;
    std::string config_hash_;
    std::function<Meta()> meta_;
    std::shared_ptr<DropOldestQueue<FrameResult>> queue_;
    std::atomic<bool> recording_{false};
    // The take's reference video (owned by the take thread, offered to by the pipeline's
    // captureFrame(); video_users_ tells the take thread when no offer is running any more).
    std::atomic<ReferenceVideo*> video_{nullptr};
    std::atomic<int> video_users_{0};
    std::atomic<int> frame_format_{0}, frame_width_{0}, frame_height_{0};
    std::string video_path_;  // take thread
    std::atomic<bool> stopping_{false};
    std::mutex mutex_;  // commands_ and the wake-up
    std::condition_variable wake_;
    std::vector<Command> commands_;
    mutable std::mutex status_mutex_;
    TakeStatus status_;
    std::thread thread_;
};

}  // namespace facebox
