// The validated description of a face layout and the per-stage parameters, as the pipeline
// sees them. The config parser (firmware-app/config/config.cpp) fills these from TOML once, after
// one validation pass; the pipeline trusts them (indices in range, names unique).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "pipeline/types.hpp"

namespace facebox {

struct MarkerDef {
    std::string name;
    MarkerColor color = MarkerColor::Blue;
    Vec2 at;             // nominal position in pixels (initial acquisition without a profile)
    int window_w = 28;   // search window size in pixels
    int window_h = 28;
    int region = 0;      // index into Layout::regions
    // A dot no blendshape moves (nose bridge, forehead): it moves only when the helmet slips,
    // and the pipeline removes that motion from every marker before the solve (slip.hpp).
    bool rigid = false;
};

struct GroupDef {
    std::string name;
    int region = 0;      // index into Layout::regions
};

struct BlendshapeDef {
    std::string name;    // ARKit spelling where one fits (protocols.md section 4)
    int group = 0;       // index into Layout::groups
    // Per-marker multiplier applied to the group's pose offset, indexed by marker index over
    // the whole layout (size == markers.size()); 0 outside the group's region.
    std::vector<float> influence;
};

// The actor's eye: Left is the actor's left, the picture's right (the camera faces the actor).
enum class EyeSide : std::uint8_t { Left, Right };

// An eye measured from the image (pipeline/eyes.hpp), inside a window that follows markers
// near it, so it moves with the face and with the helmet's slip.
struct EyeDef {
    EyeSide side = EyeSide::Left;
    // Marker indices (into Layout::markers, at least one, no repeats). The window's centre is
    // their mean tracked position + offset; a lost anchor is left out, the others' mean taken
    // at their nominal `at` mean plus their own displacement, so one lost anchor does not pull
    // the window.
    std::vector<int> anchors;
    Vec2 offset;        // window centre minus the anchors' mean, px
    int window_w = 96;  // px
    int window_h = 64;
};

struct Layout {
    std::vector<std::string> regions;   // in order of first appearance in the config
    std::vector<MarkerDef> markers;     // config order
    std::vector<GroupDef> groups;       // config order (= live calibration order)
    std::vector<BlendshapeDef> blendshapes;  // config order (= output column order)
    std::vector<EyeDef> eyes;                // config order; at most one per side

    [[nodiscard]] int markerIndex(const std::string& name) const;
    [[nodiscard]] int groupIndex(const std::string& name) const;
    [[nodiscard]] int blendshapeIndex(const std::string& name) const;
    // Marker indices belonging to a region, ascending.
    [[nodiscard]] std::vector<int> regionMarkers(int region) const;
    // Blendshape indices whose group belongs to a region, ascending.
    [[nodiscard]] std::vector<int> regionBlendshapes(int region) const;
};

enum class Prediction { None, Velocity, Acceleration };

// How a pixel's chroma distance is measured (pipeline/chroma_key.hpp). Chroma: the thesis'
// distance as it is. WindowLuma: scaled, per window, by key_reference_luma over the luma of
// the skin around the window, so that a brighter or darker picture keys the same.
enum class KeyMode { Chroma, WindowLuma };

struct TrackingParams {
    float threshold_low = 0.10F;   // chroma distance mapped to weight 0
    float threshold_high = 0.50F;  // chroma distance mapped to weight 1
    KeyMode key = KeyMode::Chroma;
    // WindowLuma: the skin luma (0..1, BT.601 Y' of limited range) at which the distance is
    // the thesis' one; a window whose skin is darker has its distances scaled up (at most
    // kMaxKeyGain times, chroma_key.hpp), a brighter one down.
    float key_reference_luma = 0.5F;
    Prediction prediction = Prediction::Acceleration;
    // A window whose keyed mass (sum of weights, in fully-keyed-pixel units) is below this is
    // empty: the marker keeps its last position and is flagged lost.
    float min_mass = 3.0F;
    // Centre-of-mass passes per frame: the 2nd re-centres the window on the 1st result, which
    // removes the bias of a dot cut by the window edge when the prediction was off. Passes
    // stop early once the centroid moves less than 0.5 px (the dot was not cut).
    int iterations = 2;
    // Re-acquisition of lost markers: search this many times the marker's window around where
    // the calibrated model (or, without a profile, the region's tracked neighbours) put it.
    float reacquire_scale = 3.0F;
    // Windows sized to the dot and the prediction's own recent error (up to the configured
    // size, which they grow back to when a dot is missed or lost), with the final centre of
    // mass always taken in a dot-sized window: fewer bytes read, and a neighbour's dot near
    // the window's edge no longer pulls the centre (docs/ARCHITECTURE.md). false: every pass
    // in the configured window, as the thesis.
    bool adaptive_windows = true;
};

enum class SmoothingFilter { None, MovingAverage, OneEuro };

struct SmoothingParams {
    SmoothingFilter filter = SmoothingFilter::MovingAverage;
    int samples = 4;               // moving average window (thesis: 4)
    double min_cutoff_hz = 1.0;    // One Euro: cutoff at rest
    double beta = 0.01;            // One Euro: cutoff increase per px/s of speed
    double d_cutoff_hz = 1.0;      // One Euro: cutoff of the speed estimate
};

struct SolverParams {
    // Tikhonov (ridge) term, relative: lambda^2 = regularization * trace(B^T B) / n per region.
    // Keeps opposing blendshapes (jawLeft vs jawRight) from growing large weights that cancel.
    double regularization = 1e-3;
};

}  // namespace facebox
