// LTC in (hal/ltc_input.hpp): libltc's own encoder writes LTC into a sample buffer, which goes
// through facebox's decoder, sample clock and tracker as the ALSA thread feeds them. Checked:
// the timecodes (sequence, rates, midnight), where each frame starts (against where the
// encoder put it), the sample-to-monotonic mapping under scheduling delays, and the published
// LTC offset. The ALSA capture itself runs in the VM (tests/vm/scenarios/ltc.sh).
#include <gtest/gtest.h>
#include <ltc.h>

#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "hal/ltc_input.hpp"

namespace facebox {
namespace {

constexpr int kRate = 48000;

// `count` LTC frames from hh:mm:ss:ff at `fps`, S16 mono, with libltc's encoder. Frame k's
// first sample is at starts[k] (the encoder writes exactly rate/fps samples a frame, the
// fraction carried over).
struct Encoded {
    std::vector<std::int16_t> samples;
    std::vector<std::int64_t> starts;
};

Encoded encodeLtc(int fps, int hours, int minutes, int seconds, int frame, int count,
                  double sample_rate = kRate, int lead_in = 0) {
    const LTC_TV_STANDARD standard = fps == 25   ? LTC_TV_625_50
                                     : fps == 24 ? LTC_TV_FILM_24
                                                 : LTC_TV_525_60;
    LTCEncoder* enc = ltc_encoder_create(sample_rate, fps, standard, 0);
    SMPTETimecode st{};
    std::snprintf(st.timezone, sizeof st.timezone, "+0000");
    st.years = 26;
    st.months = 12;
    st.days = 24;
    st.hours = static_cast<unsigned char>(hours);
    st.mins = static_cast<unsigned char>(minutes);
    st.secs = static_cast<unsigned char>(seconds);
    st.frame = static_cast<unsigned char>(frame);
    ltc_encoder_set_timecode(enc, &st);
    Encoded out;
    out.samples.assign(static_cast<std::size_t>(lead_in), 0);  // silence before the LTC
    for (int k = 0; k < count; ++k) {
        out.starts.push_back(static_cast<std::int64_t>(out.samples.size()));
        ltc_encoder_encode_frame(enc);
        ltcsnd_sample_t* buf = nullptr;
        const int n = ltc_encoder_get_bufferptr(enc, &buf, 1);
        for (int i = 0; i < n; ++i) {
            out.samples.push_back(
                static_cast<std::int16_t>((static_cast<int>(buf[i]) - 128) * 200));
        }
        ltc_encoder_inc_timecode(enc);
    }
    ltc_encoder_free(enc);
    return out;
}

std::vector<LtcFrame> decodeAll(const std::vector<std::int16_t>& samples, int fps_guess,
                                std::size_t chunk = 480) {
    LtcDecoder decoder(kRate, fps_guess);
    std::vector<LtcFrame> frames;
    LtcFrame f;
    for (std::size_t at = 0; at < samples.size(); at += chunk) {
        decoder.write(samples.data() + at, std::min(chunk, samples.size() - at));
        while (decoder.read(f)) frames.push_back(f);
    }
    return frames;
}

int frameOfDay(const LtcFrame& f, int fps) {
    return ((f.hours * 60 + f.minutes) * 60 + f.seconds) * fps + f.frames;
}

TEST(LtcDecoder, DecodesLibltcEncodedLtcAtEachRate) {
    for (const int fps : {24, 25, 30}) {
        const Encoded e = encodeLtc(fps, 10, 59, 58, 3, 3 * fps, kRate, 1000);
        const std::vector<LtcFrame> frames = decodeAll(e.samples, fps);
        // libltc needs a frame or so to lock on; every later frame is decoded, in order.
        ASSERT_GE(frames.size(), e.starts.size() - 2) << fps;
        const int first = ((10 * 60 + 59) * 60 + 58) * fps + 3;
        double worst = 0.0;
        double first_error = 0.0;
        for (const LtcFrame& f : frames) {
            const int k = frameOfDay(f, fps) - first;
            ASSERT_GE(k, 0) << fps;
            ASSERT_LT(k, static_cast<int>(e.starts.size())) << fps;
            EXPECT_FALSE(f.reverse);
            // Where the frame starts, against where the encoder put it.
            const double err =
                static_cast<double>(f.start_sample - e.starts[static_cast<std::size_t>(k)]);
            const double length = static_cast<double>(f.end_sample - f.start_sample + 1);
            if (&f == &frames.front()) {
                // The frame libltc locks on (after silence) is placed up to ~13 samples late.
                first_error = err;
                EXPECT_LE(std::abs(err), 16.0) << fps;
                continue;
            }
            worst = std::max(worst, std::abs(err));
            EXPECT_NEAR(length, static_cast<double>(kRate) / fps, 2.0) << fps;
            EXPECT_EQ(ltcRateOfLength(length, kRate), fps);
        }
        // Every later one within 2 samples (42 us at 48 kHz) of the true start.
        EXPECT_LE(worst, 2.0) << fps;
        std::printf(
            "LTC %d fps: %zu frames decoded of %zu; start error: first frame %.0f "
            "samples, then <= %.0f\n",
            fps, frames.size(), e.starts.size(), first_error, worst);
    }
}

TEST(LtcDecoder, ChunkSizeDoesNotMatterAndMidnightWraps) {
    const Encoded e = encodeLtc(25, 23, 59, 59, 20, 20);
    const std::vector<LtcFrame> a = decodeAll(e.samples, 25, 64);
    const std::vector<LtcFrame> b = decodeAll(e.samples, 25, 4800);
    ASSERT_EQ(a.size(), b.size());
    ASSERT_GE(a.size(), 15U);
    bool wrapped = false;
    for (std::size_t i = 0; i < a.size(); ++i) {
        EXPECT_EQ(frameOfDay(a[i], 25), frameOfDay(b[i], 25));
        EXPECT_EQ(a[i].start_sample, b[i].start_sample);
        if (a[i].hours == 0 && a[i].minutes == 0 && a[i].seconds == 0) wrapped = true;
    }
    EXPECT_TRUE(wrapped) << "23:59:59:24 is followed by 00:00:00:00";
}

TEST(LtcDecoder, SilenceAndNoiseDecodeNothing) {
    std::vector<std::int16_t> silence(kRate, 0);
    EXPECT_TRUE(decodeAll(silence, 30).empty());
    std::mt19937 rng(7);
    std::normal_distribution<double> noise(0.0, 3000.0);
    std::vector<std::int16_t> hiss(kRate);
    for (auto& s : hiss) s = static_cast<std::int16_t>(std::clamp(noise(rng), -32000.0, 32000.0));
    EXPECT_TRUE(decodeAll(hiss, 30).empty());
}

// Reads come late by a random scheduling delay (0-8 ms, sometimes 30); the clock keeps the
// least delayed anchor, so a sample's monotonic time is known to well under a millisecond.
TEST(SampleClock, EarliestObservationWins) {
    SampleClock clock(kRate);
    EXPECT_FALSE(clock.ready());
    const std::int64_t t0 = 7'000'000'000;  // monotonic time of sample 0
    std::mt19937 rng(3);
    std::uniform_real_distribution<double> delay_ms(0.0, 8.0);
    double worst_ms = 0.0;
    std::int64_t captured = 0;
    for (int read = 0; read < 500; ++read) {  // 10 ms reads, 5 s
        captured += 480;
        double d = delay_ms(rng);
        if (read % 37 == 0) d = 30.0;
        const std::int64_t truth = t0 + captured * 1'000'000'000LL / kRate;
        clock.observe(captured, truth + static_cast<std::int64_t>(d * 1e6));
        if (read >= 20) {
            const std::int64_t s = captured - 1000;
            const double err =
                static_cast<double>(clock.monotonicAt(s) - (t0 + s * 1'000'000'000LL / kRate)) *
                1e-6;
            EXPECT_GE(err, 0.0);  // never early: every observation is at or after the truth
            worst_ms = std::max(worst_ms, err);
        }
    }
    EXPECT_TRUE(clock.ready());
    EXPECT_LT(worst_ms, 0.5);
    std::printf("sample clock: worst error %.3f ms with 0-8 ms read delays\n", worst_ms);
}

// The whole chain without ALSA: samples in 10 ms reads with random delays, decoded, each
// frame's start mapped to monotonic time, the offset published. The published LTC time of day
// minus monotonic matches the truth (LTC 14:00:00:00 at the monotonic instant t0 of sample 0).
TEST(LtcTracker, PublishedOffsetMatchesTheGeneratedLtc) {
    const int fps = 30;
    const Encoded e = encodeLtc(fps, 14, 0, 0, 0, 4 * fps);
    const std::int64_t t0 = 123'456'789'000;
    const std::int64_t truth = 14LL * 3600 * 1'000'000'000 - t0;
    LtcDecoder decoder(kRate, fps);
    SampleClock clock(kRate);
    LtcTracker tracker(kRate, fps);
    LtcReference reference;
    std::mt19937 rng(11);
    std::uniform_real_distribution<double> delay_ms(0.0, 5.0);
    LtcFrame f;
    int published = 0;
    double worst_ms = 0.0;
    for (std::size_t at = 0; at < e.samples.size(); at += 480) {
        const std::size_t n = std::min<std::size_t>(480, e.samples.size() - at);
        const std::int64_t captured = static_cast<std::int64_t>(at + n);
        clock.observe(captured, t0 + captured * 1'000'000'000LL / kRate +
                                    static_cast<std::int64_t>(delay_ms(rng) * 1e6));
        decoder.write(e.samples.data() + at, n);
        while (decoder.read(f)) {
            const std::int64_t start = clock.monotonicAt(f.start_sample);
            const std::int64_t offset = tracker.onFrame(f, start, reference);
            ++published;
            if (published > fps) {  // after the first second: the smoothing has settled
                worst_ms = std::max(worst_ms, std::abs(static_cast<double>(offset - truth)) * 1e-6);
            }
            EXPECT_TRUE(reference.lockedAt(start + 500'000'000));
            EXPECT_FALSE(reference.lockedAt(start + 1'000'000'000));
        }
    }
    EXPECT_GT(published, 3 * fps);
    EXPECT_EQ(tracker.ltcRate(), fps);
    EXPECT_LT(worst_ms, 0.5);
    std::printf("LTC offset error after 1 s: worst %.3f ms\n", worst_ms);
}

// A new LTC start time (the generator jumped) is taken at once, not smoothed over.
TEST(LtcTracker, JumpsAreTakenAtOnce) {
    LtcTracker tracker(kRate, 25);
    LtcReference reference;
    LtcFrame f;
    f.hours = 1;
    f.start_sample = 0;
    f.end_sample = kRate / 25 - 1;
    const std::int64_t a = tracker.onFrame(f, 1'000'000'000, reference);
    EXPECT_EQ(a, 3600LL * 1'000'000'000 - 1'000'000'000);
    f.hours = 2;
    const std::int64_t b = tracker.onFrame(f, 1'040'000'000, reference);
    EXPECT_EQ(b, 7200LL * 1'000'000'000 - 1'040'000'000);
    EXPECT_EQ(reference.offsetNs(), b);
}

// No such ALSA device: the input says why, with ALSA's own message, and keeps retrying.
TEST(LtcInput, MissingDeviceIsReported) {
    LtcInput input("hw:CARD=facebox_no_such_card", kRate, 30);
    input.start();
    for (int i = 0; i < 50 && input.status().error.empty(); ++i) {
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    const LtcStatus s = input.status();
    input.stop();
    EXPECT_FALSE(s.running);
    EXPECT_NE(s.error.find("cannot open hw:CARD=facebox_no_such_card"), std::string::npos)
        << s.error;
    EXPECT_EQ(s.frames, 0U);
    EXPECT_FALSE(input.reference().lockedAt(0));
}

}  // namespace
}  // namespace facebox
