// The `demo:` camera: a SynthSession rendered frame by frame, so facebox runs out of the box
// without a camera (SPEC section 2, `facebox run --demo`).
//
// The daemon paces it in real time and loops it forever; offline users (tests, `facebox
// replay demo:`) get one session as fast as it renders. Either way the session's ground truth
// and calibration schedule stay reachable through session(): with no profile yet, the daemon
// calibrates itself from the demo's own calibration segment at start.
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <vector>

#include "hal/frame_source.hpp"
#include "hal/synth/session.hpp"

namespace facebox {

class DemoSource : public FrameSource {
public:
    // options.layout must be set. Throws facebox::Error for a bad size or rate.
    explicit DemoSource(const SourceOptions& options);
    DemoSource(const SourceOptions& options, const SynthOptions& synth);

    [[nodiscard]] const SourceInfo& info() const override { return info_; }
    ReadStatus read(FrameView& frame) override;

    [[nodiscard]] const SynthSession& session() const { return *session_; }
    // Session frame (0 .. frameCount()-1) of the frame last read: sequence modulo the length.
    [[nodiscard]] int lastSessionFrame() const { return last_frame_; }

private:
    void pace(std::uint64_t sequence);

    SourceOptions options_;
    std::unique_ptr<SynthSession> session_;
    SourceInfo info_;
    std::vector<std::uint8_t> buffer_;
    std::uint64_t sequence_ = 0;
    int last_frame_ = -1;
    std::chrono::steady_clock::time_point epoch_;
    std::int64_t epoch_ns_ = 0;  // steady clock at frame 0 (realtime only)
};

// The synthetic options the demo camera uses for a source request (size, rate, seed).
SynthOptions demoSynthOptions(const SourceOptions& options);

std::unique_ptr<FrameSource> openDemoSource(const SourceOptions& options);

// The session behind a demo source, or nullptr if `source` is not one.
const SynthSession* demoSession(const FrameSource& source);

}  // namespace facebox
