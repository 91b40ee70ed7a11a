// Small helpers on the basic types.
#include "pipeline/types.hpp"

#include <algorithm>
#include <cmath>

namespace facebox {

Rect centredWindow(Vec2 centre, int w, int h, int frame_width, int frame_height) {
    // The w integers nearest to cx start at floor(cx - (w - 1) / 2 + 0.5).
    const int x0 = static_cast<int>(std::floor(centre.x - 0.5F * static_cast<float>(w) + 1.0F));
    const int y0 = static_cast<int>(std::floor(centre.y - 0.5F * static_cast<float>(h) + 1.0F));
    Rect r{x0, y0, x0 + w, y0 + h};
    r.x0 = std::clamp(r.x0, 0, frame_width);
    r.x1 = std::clamp(r.x1, 0, frame_width);
    r.y0 = std::clamp(r.y0, 0, frame_height);
    r.y1 = std::clamp(r.y1, 0, frame_height);
    return r;
}

}  // namespace facebox
