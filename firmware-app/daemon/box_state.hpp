// What the box is doing, as one value: the status page, /api/status, sd_notify STATUS=, the
// log and the preview overlay all show it by the one name table below.
#pragma once

#include <string_view>

namespace facebox {

enum class BoxState {
    NoCamera,     // no stream (absent, lost, opening)
    Searching,    // streaming, but most markers are not found (face out of view)
    Tracking,     // streaming and most markers found
    Calibrating,  // a live calibration is in progress
};

// "no camera" | "searching" | "tracking" | "calibrating" (the API's strings, docs/API.md).
std::string_view boxStateName(BoxState state);

}  // namespace facebox
