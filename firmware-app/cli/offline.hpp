// Shared pieces of the offline commands (calibrate, replay) and of the demo's
// self-calibration: frame-range arguments, opening an input against a config, and
// calibrating from a recorded source.
#pragma once

#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "firmware-app/config/config.hpp"
#include "firmware-app/cli/progress.hpp"
#include "hal/frame_source.hpp"
#include "hal/synth/session.hpp"
#include "pipeline/profile.hpp"

namespace facebox {

// "A-B", inclusive, 0 <= A <= B. `what` names the argument in errors ("--rest").
FrameRange parseFrameRange(const std::string& text, const std::string& what);
// "GROUP=A-B".
std::pair<std::string, FrameRange> parsePoseArgument(const std::string& text);

// Source options from the config's camera section; live: paced in real time and looping
// (the daemon), else as fast as possible, once (offline tools).
SourceOptions sourceOptions(const Config& config, bool live);

// Opens SRC for offline use with the config's camera size and rate; errors if the source's
// frame size differs from the config's (marker positions would not fit).
std::unique_ptr<FrameSource> openOfflineInput(const Config& config, const std::string& spec);

// Tracks `source` from its first frame and averages the rest range and each group's range
// (group_ranges[g] for layout group g); with eye_ranges (kEyeStepCount of them, in EyeStep
// order, for a layout with eyes) the eyes are calibrated too, else from the rest range alone.
// Errors name the range and the marker when a marker is never tracked inside a range, or when
// the source ends before a range does.
Profile calibrateFromSource(const Config& config, FrameSource& source, const FrameRange& rest,
                            const std::vector<FrameRange>& group_ranges,
                            const std::vector<FrameRange>& eye_ranges, Progress* progress);

// One line per quality finding, for the terminal.
std::string qualitySummary(const Profile& profile);

// Throws unless `profile` (read from `path`) fits the config: its layout, every position inside
// the camera's frame, and made through the config's [camera.lens] (storage/profile_io.hpp).
void checkProfileFits(const Profile& profile, const Config& config, const std::string& path);

}  // namespace facebox
