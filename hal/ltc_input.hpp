// LTC (linear timecode) in from an ALSA capture input (issue 14, docs/TIMECODE.md): a
// timecode generator into a USB audio dongle. Three parts, so that all but ALSA is testable on
// a machine without sound hardware:
//   LtcDecoder   libltc's decoder over S16 mono samples: LTC frames with the sample positions
//                where they start and end
//   SampleClock  sample position -> CLOCK_MONOTONIC, from (samples read + still buffered, the
//                time of the read), keeping the earliest (least delayed) observation
//   LtcInput     the ALSA capture thread ("fb-ltc") feeding both, publishing each frame's
//                "LTC time of day minus monotonic" into an LtcReference that the daemon's
//                TimecodeClock reads per camera frame
// SMPTE 12M: an LTC frame's timecode is the time at the frame's start (the first transition of
// bit 0), so that sample's monotonic time *is* that timecode.
#pragma once

#include <atomic>
#include <climits>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "pipeline/timecode.hpp"

struct LTCDecoder;

namespace facebox {

struct LtcFrame {
    int hours = 0, minutes = 0, seconds = 0, frames = 0;
    std::int64_t start_sample = 0;  // the first sample of the frame (bit 0's first transition)
    std::int64_t end_sample = 0;    // its last sample
    bool reverse = false;           // played backwards
};

class LtcDecoder {
  public:
    // `fps_guess`: the expected LTC rate, only a start for libltc's bit-length tracking.
    LtcDecoder(int sample_rate, int fps_guess);
    ~LtcDecoder();
    LtcDecoder(const LtcDecoder&) = delete;
    LtcDecoder& operator=(const LtcDecoder&) = delete;

    // The next `n` samples of the stream (positions count from the first sample ever written).
    void write(const std::int16_t* samples, std::size_t n);
    // The next decoded frame, if any.
    bool read(LtcFrame& frame);
    [[nodiscard]] std::int64_t position() const { return position_; }

  private:
    LTCDecoder* decoder_ = nullptr;
    std::int64_t position_ = 0;
};

// The LTC rate a frame's length says (24, 25 or 30; 0 when it fits none).
int ltcRateOfLength(double samples_per_frame, int sample_rate);

// Sample position -> monotonic time. observe(n, t): at monotonic time t, samples [0, n) had
// been captured (read + still in the buffer). Scheduling only ever makes t late, so the
// earliest anchor t - n / rate over a window is the truth's tightest estimate; two windows
// of ~1 s are kept so the sound card's drift against the monotonic clock is followed.
class SampleClock {
  public:
    explicit SampleClock(int sample_rate) : rate_(sample_rate) {}
    void observe(std::int64_t samples_captured, std::int64_t monotonic_ns);
    [[nodiscard]] bool ready() const { return have_; }
    [[nodiscard]] std::int64_t monotonicAt(std::int64_t sample) const;

  private:
    [[nodiscard]] std::int64_t anchor() const;
    int rate_;
    bool have_ = false;
    std::int64_t window_start_ns_ = 0;
    std::int64_t current_min_ = INT64_MAX;  // anchors: monotonic ns of sample 0
    std::int64_t previous_min_ = INT64_MAX;
};

// The latest LTC frame as "LTC time of day minus CLOCK_MONOTONIC" and the monotonic time it
// started. Written by the LTC thread, read per camera frame (two atomics; a reader seeing one
// new and one old value is off by nothing that matters: both move by < 1 ms between frames).
class LtcReference {
  public:
    void publish(std::int64_t ltc_minus_monotonic_ns, std::int64_t frame_start_monotonic_ns) {
        offset_ns_.store(ltc_minus_monotonic_ns, std::memory_order_relaxed);
        last_ns_.store(frame_start_monotonic_ns, std::memory_order_release);
    }
    // Locked at monotonic time `t`: a frame started less than `lost_after_ns` before t.
    [[nodiscard]] bool lockedAt(std::int64_t t, std::int64_t lost_after_ns = 1'000'000'000) const {
        const std::int64_t last = last_ns_.load(std::memory_order_acquire);
        return last != kNever && t - last < lost_after_ns;
    }
    [[nodiscard]] std::int64_t offsetNs() const {
        return offset_ns_.load(std::memory_order_relaxed);
    }
    [[nodiscard]] std::int64_t lastNs() const { return last_ns_.load(std::memory_order_acquire); }

  private:
    static constexpr std::int64_t kNever = INT64_MIN;
    std::atomic<std::int64_t> offset_ns_{0};
    std::atomic<std::int64_t> last_ns_{kNever};
};

struct LtcStatus {
    std::string device;
    bool running = false;      // the capture device is open and being read
    Timecode last;             // the last decoded frame (at its own rate)
    int ltc_rate = 0;          // measured from the frames' length (0: none yet)
    std::uint64_t frames = 0;  // decoded since start
    std::string error;         // why the capture is not running
};

// Accepts a decoded frame with its monotonic start and publishes it: the offset is smoothed
// (a frame's start is known to a fraction of a millisecond, the smoothing takes that jitter
// out), and a jump of more than a frame (a new LTC start time, a generator restart) is taken
// at once. Separate from the ALSA thread for the tests.
class LtcTracker {
  public:
    explicit LtcTracker(int sample_rate, int fps_guess)
        : rate_(sample_rate), fps_guess_(fps_guess) {}
    // Returns the published offset (LTC time of day minus monotonic, ns).
    std::int64_t onFrame(const LtcFrame& frame, std::int64_t start_monotonic_ns,
                         LtcReference& reference);
    [[nodiscard]] int ltcRate() const { return ltc_rate_; }

  private:
    int rate_;
    int fps_guess_;
    int ltc_rate_ = 0;
    double samples_per_frame_ = 0.0;
    bool have_ = false;
    double offset_ns_ = 0.0;
};

class LtcInput {
  public:
    // `fps`: the expected LTC rate ([timecode] rate; 50 and 60 use 25/30 LTC).
    LtcInput(std::string device, int sample_rate, int fps);
    ~LtcInput();
    LtcInput(const LtcInput&) = delete;
    LtcInput& operator=(const LtcInput&) = delete;

    void start();  // the capture thread; a device that cannot be opened is retried every second
    void stop();
    [[nodiscard]] const LtcReference& reference() const { return reference_; }
    [[nodiscard]] LtcStatus status() const;

  private:
    void run();
    bool captureOnce();  // open, read until an error or stop; false if it could not open

    std::string device_;
    int sample_rate_;
    int fps_;
    LtcReference reference_;
    std::atomic<bool> stopping_{false};
    mutable std::mutex status_mutex_;
    LtcStatus status_;
    std::thread thread_;
};

}  // namespace facebox
