// A calibration profile: the actor's rest pose and each group's captured pose, the layout it
// was made for, and the quality report of the basis derived from it. Serialised to JSON by
// firmware-app/storage/profile_io.cpp; this header is pure data.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "pipeline/layout.hpp"
#include "pipeline/types.hpp"

namespace facebox {

// A pair of blendshape vectors of one region with |cosine| above the reporting threshold.
// cosine > 0: nearly parallel, the solver cannot tell them apart (warning for the actor).
// cosine < 0: nearly opposite ("opposing", e.g. jawLeft/jawRight), expected and fine.
struct BasisPair {
    std::string region;
    std::string a;
    std::string b;
    double cosine = 0.0;
    [[nodiscard]] bool opposing() const { return cosine < 0.0; }
};

struct RegionQuality {
    std::string region;
    int markers = 0;
    int blendshapes = 0;
    double condition = 0.0;  // sigma_max / sigma_min of the region's basis (inf if singular)
    double sigma_min = 0.0;  // smallest singular value, pixels
};

struct QualityReport {
    std::vector<RegionQuality> regions;
    std::vector<BasisPair> pairs;
    // Human-readable lines an actor or operator must see (parallel pairs, ill-conditioned or
    // zero-motion blendshapes). Opposing pairs are not warnings.
    std::vector<std::string> warnings;
};

inline constexpr int kEyeStepCount = 7;  // pipeline/eye_solver.hpp names them

// One eye's state as calibration captured it: medians over the captured frames, in the
// picture's pixels with the slip undone.
struct EyeSample {
    Vec2 pupil;              // median over the frames the pupil was found in
    float upper_lid = 0.0F;  // medians over all frames
    float lower_lid = 0.0F;
    float iris_radius = 0.0F;
    float found = 0.0F;  // fraction of the frames the pupil was found in
    int frames = 0;      // 0: not captured
};

// One Layout::eyes entry's calibration.
struct EyeProfile {
    EyeSide side = EyeSide::Left;
    EyeSample rest;
    std::array<EyeSample, kEyeStepCount> steps{};  // frames == 0 where not captured
};

struct Profile {
    std::string name;                       // e.g. actor name or file stem
    std::string created_utc;                // ISO 8601, set by whoever saves it
    std::string layout_fingerprint;         // layoutFingerprint() of the layout it was made for
    std::vector<std::string> markers;       // marker names, layout order
    std::vector<std::string> groups;        // group names, layout order
    std::vector<Vec2> rest;                 // [marker]
    std::vector<std::vector<Vec2>> poses;   // [group][marker]
    // One per Layout::eyes, in its order (pipeline/eye_solver.hpp); empty: made without eyes
    // (a layout without [[eye]], or a profile older than them): the eye channels stay 0.
    std::vector<EyeProfile> eyes;
    // The camera's lens correction it was calibrated through (hal/lens.hpp lensFingerprint:
    // "none" without a [camera.lens]); empty: not recorded (a profile older than this), not
    // checked.
    std::string lens;
    QualityReport quality;
};

}  // namespace facebox
