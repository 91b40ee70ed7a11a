// The synthetic face behind SynthSession: where each marker sits for given blendshape weights.
//
// The model is linear in the weights, exactly the model the solver assumes (SPEC 1.5):
//     marker_i(w) = rest_i + sum_j w_j * D_j,i,   D_j = field_g(j) (.) influence_j
// where field_g is the displacement (pixels at weight 1) that group g's pose gives every
// marker of its region, and influence_j is the blendshape's per-marker multiplier from the
// config. So when a group's blendshapes have influences summing to 1 on each marker, holding
// all of them at 1 reproduces the group's field, which is what calibration captures.
//
// Fields for the group names of the shipped default layout (jaw_open, smile, pucker, ...) are
// anatomical: Gaussian "muscle pulls" and a jaw drop that grows with the distance below the
// mouth, laid out for a face framed like the default layout at 1280x720 and scaled to the
// frame size. Any other group name gets a smooth pseudo-random field seeded by its name, so a
// user's own layout can always be rendered (and calibrated, and solved).
#pragma once

#include <cstdint>
#include <span>
#include <string_view>
#include <vector>

#include "pipeline/layout.hpp"
#include "pipeline/types.hpp"

namespace facebox::synth {

class FaceModel {
public:
    FaceModel(const Layout& layout, int width, int height, std::uint64_t seed);

    [[nodiscard]] int markerCount() const { return static_cast<int>(rest_.size()); }
    [[nodiscard]] int blendshapeCount() const { return static_cast<int>(shapes_.size()); }
    [[nodiscard]] std::span<const Vec2> rest() const { return rest_; }
    // Group g's field over all markers (zero outside the group's region).
    [[nodiscard]] std::span<const Vec2> groupField(int g) const { return fields_[g]; }
    // D_j over all markers.
    [[nodiscard]] std::span<const Vec2> displacement(int j) const { return shapes_[j]; }

    // Marker positions for weights (layout order), without camera shake.
    void pose(std::span<const float> weights, std::span<Vec2> out) const;

private:
    std::vector<Vec2> rest_;
    std::vector<std::vector<Vec2>> fields_;  // per group, per marker
    std::vector<std::vector<Vec2>> shapes_;  // per blendshape, per marker
};

// True if `group` has an anatomical field (otherwise it gets a seeded random one).
bool hasAnatomicalField(std::string_view group);

}  // namespace facebox::synth
