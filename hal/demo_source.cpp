// The `demo:` frame source (see demo_source.hpp).
//
// Timestamps: offline, frame n is stamped n / fps (ns), exactly. In real time, the stamp is
// the steady-clock time the frame was due (the same clock as a V4L2 kernel timestamp,
// CLOCK_MONOTONIC), still spaced exactly 1 / fps, so the daemon's latency figures mean the same
// with the demo as with a camera. Sequence numbers keep increasing across loops.
#include "hal/demo_source.hpp"

#include <string>
#include <thread>

#include "pipeline/error.hpp"

namespace facebox {

SynthOptions demoSynthOptions(const SourceOptions& options) {
    SynthOptions s;
    s.width = options.width;
    s.height = options.height;
    s.fps = options.fps;
    s.seed = options.seed;
    return s;
}

DemoSource::DemoSource(const SourceOptions& options)
    : DemoSource(options, demoSynthOptions(options)) {}

DemoSource::DemoSource(const SourceOptions& options, const SynthOptions& synth)
    : options_(options) {
    if (options.layout == nullptr) throw Error("demo: needs a layout to render");
    session_ = std::make_unique<SynthSession>(*options.layout, synth);
    const SynthOptions& s = session_->options();
    info_.description = "demo camera (synthetic, seed " + std::to_string(s.seed) + "), " +
                        std::to_string(s.width) + "x" + std::to_string(s.height);
    info_.width = s.width;
    info_.height = s.height;
    info_.fps = s.fps;
    info_.frames = options.loop ? -1 : session_->frameCount();
    buffer_.resize(static_cast<std::size_t>(s.width) * s.height * 2);
}

void DemoSource::pace(std::uint64_t sequence) {
    using Clock = std::chrono::steady_clock;
    const auto period = std::chrono::duration<double>(1.0 / session_->options().fps);
    if (sequence == 0) {
        epoch_ = Clock::now();
        epoch_ns_ = std::chrono::duration_cast<std::chrono::nanoseconds>(epoch_.time_since_epoch()).count();
        return;
    }
    auto due = epoch_ + std::chrono::duration_cast<Clock::duration>(period * static_cast<double>(sequence));
    const auto now = Clock::now();
    if (now - due > std::chrono::duration_cast<Clock::duration>(period * 2.0)) {
        // The consumer stalled: a camera would have dropped those frames. Restart the clock
        // rather than bursting to catch up.
        epoch_ += now - due;
        due = now;
        epoch_ns_ = std::chrono::duration_cast<std::chrono::nanoseconds>(epoch_.time_since_epoch()).count();
    }
    std::this_thread::sleep_until(due);
}

ReadStatus DemoSource::read(FrameView& frame) {
    const int count = session_->frameCount();
    if (count <= 0) return ReadStatus::End;
    if (!options_.loop && sequence_ >= static_cast<std::uint64_t>(count)) return ReadStatus::End;
    if (options_.realtime) pace(sequence_);
    last_frame_ = static_cast<int>(sequence_ % static_cast<std::uint64_t>(count));
    session_->render(last_frame_, buffer_);
    const SynthOptions& s = session_->options();
    frame = FrameView{};
    frame.format = PixelFormat::Yuyv;
    frame.width = s.width;
    frame.height = s.height;
    frame.plane[0] = buffer_.data();
    frame.stride[0] = s.width * 2;
    frame.sequence = sequence_;
    frame.timestamp_ns = static_cast<std::int64_t>(static_cast<double>(sequence_) * 1e9 / s.fps);
    if (options_.realtime) frame.timestamp_ns += epoch_ns_;
    ++sequence_;
    return ReadStatus::Ok;
}

std::unique_ptr<FrameSource> openDemoSource(const SourceOptions& options) {
    return std::make_unique<DemoSource>(options);
}

const SynthSession* demoSession(const FrameSource& source) {
    const auto* demo = dynamic_cast<const DemoSource*>(&source);
    return demo == nullptr ? nullptr : &demo->session();
}

}  // namespace facebox
