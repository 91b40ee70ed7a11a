// Helmet slip: the 2-D similarity (shift, rotation, scale) that takes the rigid markers' rest
// positions to where they are now. Rigid markers (`rigid = true` in the layout: dots on the
// nose bridge or the forehead that no blendshape moves) only move when the helmet, and so the
// camera, moves against the head; removing that motion from every marker before the solve
// keeps a slipped helmet from reading as an expression.
#pragma once

#include <span>

#include "pipeline/types.hpp"

namespace facebox {

struct Similarity {
    float scale = 1.0F;
    float angle = 0.0F;  // radians, counter-clockwise in image coordinates (y down)
    Vec2 shift{};        // applied after scale and rotation
    int markers = 0;     // rigid markers it was estimated from (0: none, the identity)
    Vec2 moved{};        // how far the rigid markers' centre moved (what "slipped by" means)

    // p -> scale * R(angle) * p + shift
    [[nodiscard]] Vec2 apply(Vec2 p) const;
    // The inverse map: where a point seen at p would be without the slip.
    [[nodiscard]] Vec2 undo(Vec2 p) const;
};

// Least-squares similarity from `from` to `to` over the indices i with use[i] != 0 (Umeyama's
// estimate, in its 2-D closed form: rotation and scale from the summed dot and cross products
// of the centred points). Three or more points give the full similarity, two a shift and a
// rotation (scale 1), one a pure shift; none, the identity.
Similarity estimateSimilarity(std::span<const Vec2> from, std::span<const Vec2> to,
                              std::span<const char> use);

}  // namespace facebox
