// Small helpers on the basic types.
#include "pipeline/types.hpp"

#include <algorithm>
#include <cmath>
#include <utility>

namespace facebox {

Rect centredWindow(Vec2 centre, int w, int h, int frame_width, int frame_height) {
    // The w integers nearest to cx start at floor(cx - (w - 1) / 2 + 0.5). Computed and clamped
    // in double: a centre far outside the frame (a corrupt profile, a lost prediction) must
    // give an empty window, not a signed overflow; NaN gives an empty window too.
    const auto edges = [](float c, int size, int limit) {
        const double lo = std::floor(static_cast<double>(c) - 0.5 * size + 1.0);
        const double hi = lo + size;
        if (std::isnan(lo)) return std::pair<int, int>{0, 0};
        const auto clampTo = [limit](double v) {
            return static_cast<int>(std::clamp(v, 0.0, static_cast<double>(limit)));
        };
        return std::pair<int, int>{clampTo(lo), clampTo(hi)};
    };
    const auto [x0, x1] = edges(centre.x, w, frame_width);
    const auto [y0, y1] = edges(centre.y, h, frame_height);
    return Rect{x0, y0, x1, y1};
}

}  // namespace facebox
