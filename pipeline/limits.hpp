// Sizes a face layout (config or profile) may have: far beyond a face (the default layout has
// about 40 markers), small enough that a hostile or corrupt file is refused before it costs
// seconds or memory. docs/CONFIG.md states them.
#pragma once

#include <cstddef>

namespace facebox {

struct LayoutLimits {
    static constexpr int kMarkers = 1024;
    static constexpr int kRegions = 64;
    static constexpr int kGroups = 256;
    static constexpr int kBlendshapes = 256;
    static constexpr std::size_t kNameBytes = 64;
};

}  // namespace facebox

namespace facebox {

// The largest frame side any source may have (camera.width/height, yuyv:PATH@WxH, a video
// file, a JPEG header), checked before a frame buffer is allocated.
constexpr int kMaxFrameSide = 8192;

}  // namespace facebox
