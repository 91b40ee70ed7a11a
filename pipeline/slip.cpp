// 2-D similarity estimate (see slip.hpp). Written out rather than Eigen::umeyama: that one is
// general in dimension and builds dynamic temporaries, and the per-frame path allocates
// nothing; in 2-D the same least-squares answer is a few sums.
#include "pipeline/slip.hpp"

#include <cmath>

namespace facebox {

Vec2 Similarity::apply(Vec2 p) const {
    const float c = scale * std::cos(angle);
    const float s = scale * std::sin(angle);
    return Vec2{c * p.x - s * p.y + shift.x, s * p.x + c * p.y + shift.y};
}

Vec2 Similarity::undo(Vec2 p) const {
    const float c = std::cos(angle) / scale;
    const float s = std::sin(angle) / scale;
    const float x = p.x - shift.x;
    const float y = p.y - shift.y;
    return Vec2{c * x + s * y, -s * x + c * y};
}

Similarity estimateSimilarity(std::span<const Vec2> from, std::span<const Vec2> to,
                              std::span<const char> use) {
    double n = 0, fx = 0, fy = 0, tx = 0, ty = 0;
    for (std::size_t i = 0; i < use.size(); ++i) {
        if (!use[i]) continue;
        n += 1;
        fx += from[i].x;
        fy += from[i].y;
        tx += to[i].x;
        ty += to[i].y;
    }
    Similarity t;
    t.markers = static_cast<int>(n);
    if (n == 0) return t;
    fx /= n;
    fy /= n;
    tx /= n;
    ty /= n;
    if (n >= 2) {
        double dot = 0, cross = 0, norm = 0;
        for (std::size_t i = 0; i < use.size(); ++i) {
            if (!use[i]) continue;
            const double ax = from[i].x - fx, ay = from[i].y - fy;
            const double bx = to[i].x - tx, by = to[i].y - ty;
            dot += ax * bx + ay * by;
            cross += ax * by - ay * bx;
            norm += ax * ax + ay * ay;
        }
        if (norm > 0) {
            t.angle = static_cast<float>(std::atan2(cross, dot));
            // Scale only from three or more: two rigid dots (forehead, nose bridge: one above
            // the other) give it from their distance alone, and a brow that lifts the
            // forehead dot by a pixel reads as the camera coming closer (on the rig synth,
            // weight RMSE 0.084 -> 0.094 without any slip). A helmet slides and tilts far
            // more than it changes its distance.
            if (n >= 3) t.scale = static_cast<float>(std::sqrt(dot * dot + cross * cross) / norm);
        }
    }
    t.moved = Vec2{static_cast<float>(tx - fx), static_cast<float>(ty - fy)};
    // shift = mean(to) - s R mean(from)
    const double c = t.scale * std::cos(t.angle), s = t.scale * std::sin(t.angle);
    t.shift = Vec2{static_cast<float>(tx - (c * fx - s * fy)), static_cast<float>(ty - (s * fx + c * fy))};
    return t;
}

}  // namespace facebox
