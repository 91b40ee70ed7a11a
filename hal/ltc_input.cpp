// LTC from ALSA, decoded with libltc (see ltc_input.hpp, docs/TIMECODE.md).
#include "hal/ltc_input.hpp"

#include <alsa/asoundlib.h>
#include <ltc.h>
#include <pthread.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <vector>

#include "hal/clock.hpp"

namespace facebox {
namespace {

constexpr std::int64_t kNsPerS = 1'000'000'000LL;

// sample * 1e9 / rate without overflowing for a stream of years.
std::int64_t samplesToNs(std::int64_t samples, int rate) {
    return samples / rate * kNsPerS + samples % rate * kNsPerS / rate;
}

}  // namespace

// ---- LtcDecoder ---------------------------------------------------------------------------

LtcDecoder::LtcDecoder(int sample_rate, int fps_guess)
    : decoder_(ltc_decoder_create(sample_rate / (fps_guess > 0 ? fps_guess : 25), 32)) {}

LtcDecoder::~LtcDecoder() {
    if (decoder_ != nullptr) ltc_decoder_free(decoder_);
}

void LtcDecoder::write(const std::int16_t* samples, std::size_t n) {
    // libltc reads the buffer only (its signature predates const).
    ltc_decoder_write_s16(decoder_, const_cast<short*>(reinterpret_cast<const short*>(samples)), n,
                          static_cast<ltc_off_t>(position_));
    position_ += static_cast<std::int64_t>(n);
}

bool LtcDecoder::read(LtcFrame& frame) {
    LTCFrameExt ext{};
    if (ltc_decoder_read(decoder_, &ext) <= 0) return false;
    SMPTETimecode st{};
    ltc_frame_to_time(&st, &ext.ltc, 0);
    frame.hours = st.hours;
    frame.minutes = st.mins;
    frame.seconds = st.secs;
    frame.frames = st.frame;
    frame.reverse = ext.reverse != 0;
    frame.start_sample = ext.reverse != 0 ? ext.off_end : ext.off_start;
    frame.end_sample = ext.reverse != 0 ? ext.off_start : ext.off_end;
    return true;
}

int ltcRateOfLength(double samples_per_frame, int sample_rate) {
    if (!(samples_per_frame > 0.0)) return 0;
    const double fps = sample_rate / samples_per_frame;
    for (const int r : {24, 25, 30}) {
        if (std::abs(fps - r) < 0.5) return r;  // 29.97 counts as 30 (non-drop here)
    }
    return 0;
}

// ---- SampleClock --------------------------------------------------------------------------

void SampleClock::observe(std::int64_t samples_captured, std::int64_t monotonic_ns) {
    const std::int64_t anchor = monotonic_ns - samplesToNs(samples_captured, rate_);
    if (!have_) {
        have_ = true;
        window_start_ns_ = monotonic_ns;
    } else if (monotonic_ns - window_start_ns_ >= kNsPerS) {
        previous_min_ = current_min_;
        current_min_ = INT64_MAX;
        window_start_ns_ = monotonic_ns;
    }
    if (anchor < current_min_) current_min_ = anchor;
}

std::int64_t SampleClock::anchor() const {
    return std::min(current_min_, previous_min_);
}

std::int64_t SampleClock::monotonicAt(std::int64_t sample) const {
    return anchor() + samplesToNs(sample, rate_);
}

// ---- LtcTracker ---------------------------------------------------------------------------

std::int64_t LtcTracker::onFrame(const LtcFrame& f, std::int64_t start_monotonic_ns,
                                 LtcReference& reference) {
    const double length = static_cast<double>(f.end_sample - f.start_sample + 1);
    samples_per_frame_ = samples_per_frame_ == 0.0
                             ? length
                             : samples_per_frame_ + (length - samples_per_frame_) / 16.0;
    ltc_rate_ = ltcRateOfLength(samples_per_frame_, rate_);
    int rate = ltc_rate_;
    if (rate == 0)
        rate = fps_guess_ == 24 || fps_guess_ == 25 ? fps_guess_ : fps_guess_ == 50 ? 25 : 30;
    const std::int64_t tod_ns =
        ((static_cast<std::int64_t>(f.hours) * 60 + f.minutes) * 60 + f.seconds) * kNsPerS +
        static_cast<std::int64_t>(f.frames) * kNsPerS / rate;
    const std::int64_t raw = tod_ns - start_monotonic_ns;
    const double step = static_cast<double>(wrapDayDifferenceNs(raw - static_cast<std::int64_t>(offset_ns_)));
    // Half a frame off: a new start time (or a generator restart), taken at once.
    if (!have_ || std::abs(step) > 0.5e9 / rate) {
        offset_ns_ = static_cast<double>(raw);
        have_ = true;
    } else {
        offset_ns_ += step / 8.0;
    }
    const auto published = static_cast<std::int64_t>(std::llround(offset_ns_));
    reference.publish(published, start_monotonic_ns);
    return published;
}

// ---- LtcInput (ALSA) ----------------------------------------------------------------------

LtcInput::LtcInput(std::string device, int sample_rate, int fps)
    : device_(std::move(device)), sample_rate_(sample_rate), fps_(fps) {
    status_.device = device_;
}

LtcInput::~LtcInput() {
    stop();
}

void LtcInput::start() {
    if (thread_.joinable()) return;
    stopping_ = false;
    thread_ = std::thread([this] {
        pthread_setname_np(pthread_self(), "fb-ltc");
        run();
    });
}

void LtcInput::stop() {
    stopping_ = true;
    if (thread_.joinable()) thread_.join();
}

LtcStatus LtcInput::status() const {
    std::lock_guard lock(status_mutex_);
    return status_;
}

void LtcInput::run() {
    while (!stopping_) {
        if (!captureOnce()) {
            // The dongle is not there (yet): retry every second, as the camera does.
            for (int i = 0; i < 10 && !stopping_; ++i) {
                std::this_thread::sleep_for(std::chrono::milliseconds(100));
            }
        }
    }
}

bool LtcInput::captureOnce() {
    snd_pcm_t* pcm = nullptr;
    const auto fail = [&](const char* what, int err) {
        std::lock_guard lock(status_mutex_);
        status_.running = false;
        status_.error = std::string(what) + " " + device_ + ": " + snd_strerror(err);
        return false;
    };
    // Opened non-blocking: a busy device would otherwise block the open (and stop()) until
    // its other user lets go. Reads then block, bounded by snd_pcm_wait below.
    int err = snd_pcm_open(&pcm, device_.c_str(), SND_PCM_STREAM_CAPTURE, SND_PCM_NONBLOCK);
    if (err < 0) return fail("cannot open", err);
    snd_pcm_nonblock(pcm, 0);
    // S16 mono at the configured rate; a device that cannot do that directly ("hw:1" on a
    // stereo-only dongle) needs the "plughw:1" form, which converts.
    err = snd_pcm_set_params(pcm, SND_PCM_FORMAT_S16, SND_PCM_ACCESS_RW_INTERLEAVED, 1,
                             static_cast<unsigned>(sample_rate_), 0, 100'000);
    if (err < 0) {
        snd_pcm_close(pcm);
        return fail("cannot set S16 mono on", err);
    }
    snd_pcm_start(pcm);
    {
        std::lock_guard lock(status_mutex_);
        status_.running = true;
        status_.error.clear();
    }
    const std::size_t chunk = static_cast<std::size_t>(sample_rate_ / 100);  // 10 ms
    std::vector<std::int16_t> buffer(chunk);
    auto decoder = std::make_unique<LtcDecoder>(sample_rate_, fps_);
    auto clock = std::make_unique<SampleClock>(sample_rate_);
    LtcTracker tracker(sample_rate_, fps_);
    LtcFrame frame;
    while (!stopping_) {
        // Waits at most 200 ms, so stop() is noticed with no signal arriving.
        err = snd_pcm_wait(pcm, 200);
        if (err == 0) continue;
        snd_pcm_sframes_t n = err < 0 ? err : snd_pcm_readi(pcm, buffer.data(), chunk);
        if (n == -EAGAIN) continue;
        if (n < 0) {
            // An overrun loses samples: the positions restart with a fresh decoder and clock.
            if (snd_pcm_recover(pcm, static_cast<int>(n), 1) < 0) break;
            snd_pcm_start(pcm);
            decoder = std::make_unique<LtcDecoder>(sample_rate_, fps_);
            clock = std::make_unique<SampleClock>(sample_rate_);
            continue;
        }
        snd_pcm_sframes_t delay = 0;
        if (snd_pcm_delay(pcm, &delay) < 0) delay = 0;
        const std::int64_t now = monotonicNowNs();
        // Captured by now: what was read before, this read, and what is still buffered.
        clock->observe(decoder->position() + n + delay, now);
        decoder->write(buffer.data(), static_cast<std::size_t>(n));
        while (decoder->read(frame)) {
            tracker.onFrame(frame, clock->monotonicAt(frame.start_sample), reference_);
            std::lock_guard lock(status_mutex_);
            status_.last.hours = frame.hours;
            status_.last.minutes = frame.minutes;
            status_.last.seconds = frame.seconds;
            status_.last.frames = frame.frames;
            status_.last.subframe = 0.0F;
            status_.last.rate = tracker.ltcRate() > 0 ? tracker.ltcRate() : fps_;
            status_.ltc_rate = tracker.ltcRate();
            ++status_.frames;
        }
    }
    snd_pcm_close(pcm);
    std::lock_guard lock(status_mutex_);
    status_.running = false;
    if (!stopping_) status_.error = "capture on " + device_ + " ended; reopening";
    return true;
}

}  // namespace facebox
