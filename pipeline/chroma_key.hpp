// Chroma key: how blue or green a pixel is, straight from its BT.601 chroma samples.
//
// The thesis' distances are d_blue = 2B - R - G and d_green = 2G - R - B (R, G, B in [0, 1]),
// remapped as (d - low) / (high - low) and clamped to [0, 1]. With BT.601 limited range,
// R, G and B are Y' plus a linear function of (U - 128, V - 128), and the Y' terms cancel in
// both distances (2 - 1 - 1 = 0), so the keyed weight is clamp(a*U + b*V + c, 0, 1): one
// multiply-add pair per chroma sample, no RGB conversion. (The thesis clamped R, G, B to
// [0, 1] first; we do not, which only differs for out-of-gamut pixels.)
//
// In 4:2:2 and 4:2:0 frames one chroma sample covers 2 (or 2x2) pixels. Chroma is taken as
// co-sited with the even pixels (BT.601 / MPEG-2 siting): pixel 2k uses sample k, pixel 2k+1
// the mean of samples k and k+1 (the last pixel of a row repeats its sample). Interpolating
// matters: with one sample per pixel pair the keyed image of a 9 px dot is a staircase of
// 2 px steps and its centroid wobbles by up to 0.3 px as the dot moves; interpolated, the
// wobble is under 0.1 px. Since the weight is linear in (U, V) before the clamp, the
// interpolation is done on the unclamped weight. 4:2:0 rows use the sample row covering
// them (no vertical interpolation).
//
// Light (issue 12 item 5). Under a brightness gain g the chroma offsets (U - 128, V - 128), and
// so the distances, scale by g: a dot in a darker picture (or on a shaded cheek) keys weaker,
// its mass falls towards min_mass and it is lost; white balance moves skin and dot along
// (U, V). `[tracking] key = "window-luma"` (TrackingParams::key) scales each window's key by
// key_reference_luma / the luma of the skin around that window (windowSkinLuma: 32 luma
// bytes from the window's border, the mean of their upper half), so the distance is the one the
// pixel would have under skin of the reference luma: a gain that darkens the dot darkens its
// skin by as much and cancels. Measured on the rig synth (docs/SYNTH.md, "Lighting"): the
// thesis' key loses nothing to a +-20 or +-35 % drift with +-10 % white balance, but loses dots
// (and cannot calibrate) at half the light; this key holds the keyed mass at any light and
// loses none. The alternatives, set aside by reasoning rather than measured:
// - per-pixel luma normalisation (d / Y): divides the dot's chroma by the dot's own, dark,
//   luma and every dark pixel's noise by a small number; a dark neutral background's sensor
//   noise then keys as mass, and every kernel would read and divide by Y (the 4:2:0 kernels
//   could no longer key a pair of rows once). The window's skin is brighter and its luma is
//   measured once per window, so the key stays linear in (U, V) and every kernel runs as is;
// - thresholds relative to the window's background chroma (a per-window white-balance
//   reference): on this synth a +-10 % (even +-20 %) white-balance shift leaves skin at least
//   0.1 below threshold_low and the dots far above threshold_high, so nothing was lost to it;
//   left until footage shows skin or clothes crossing the threshold.
// The gain is limited to kMaxKeyGain (noise); the thesis' key (`chroma`) is the default, and
// with it the thresholds, the kernels and every figure are as before.
//
// Kernels compute the moments of the keyed weight image inside a window: sum w, sum w*x,
// sum w*y, in absolute pixel coordinates. The scalar kernel is the reference; the vectorised
// kernels (chroma_kernels.hpp, chroma_key_{sse41,avx2,neon}.cpp) slot in beside it through
// the same function-pointer type.
#pragma once

#include <cstdint>
#include <span>

#include "pipeline/types.hpp"

namespace facebox {

// weight = clamp(a*U + b*V + c, 0, 1)
struct ChromaKey {
    float a = 0.0F;
    float b = 0.0F;
    float c = 0.0F;
};

ChromaKey makeChromaKey(MarkerColor color, float threshold_low, float threshold_high);

// The key with its chroma distance multiplied by s (thresholds unchanged): under a brightness
// gain g the offsets (U - 128, V - 128) scale by g, so scaleKey(key, 1 / g) keys that picture
// as `key` keys the original. Still of the form clamp(a*U + b*V + c): every kernel takes it.
ChromaKey scaleKey(const ChromaKey& key, float s);

// Luma of the skin around a window, Y' in [0, 1] ((Y - 16) / 219): of kLumaSamples luma
// samples spread evenly along the window's four sides, the mean of those at or above their
// mean. The border, because the dot sits near the window's centre; the upper half, because
// what else a window holds (the dot, a neighbour's dot, the dark background past the face's
// edge, an open mouth) is darker than skin. Reads kLumaSamples bytes, on rows the kernel reads
// anyway.
constexpr int kLumaSamples = 32;
float windowSkinLuma(const FrameView& frame, const Rect& window);

// Window-luma keying: at most this much gain. A dark window's chroma noise is scaled up with
// its signal: with sensor noise of 3 levels, a dark neutral background's distance noise is
// ~0.05, and at a gain of 2.5 (0.13) its tail starts to cross threshold_low. Estimated, not
// tuned; at gain 0.4 on the rig synth the noise already costs 0.04 px (docs/SYNTH.md).
constexpr float kMaxKeyGain = 2.5F;

// The key for a window whose skin luma is `luma`: scaleKey(key, reference / luma), the gain
// limited to [1 / kMaxKeyGain, kMaxKeyGain].
ChromaKey windowLumaKey(const ChromaKey& key, float luma, float reference);

inline float keyWeight(const ChromaKey& k, std::uint8_t u, std::uint8_t v) {
    const float w = k.a * static_cast<float>(u) + k.b * static_cast<float>(v) + k.c;
    return w < 0.0F ? 0.0F : (w > 1.0F ? 1.0F : w);
}

struct WindowMoments {
    double mass = 0.0;   // sum of weights (units: fully keyed pixels)
    double sum_x = 0.0;  // sum of weight * x
    double sum_y = 0.0;  // sum of weight * y
};

using MomentsKernel = WindowMoments (*)(const FrameView& frame, const Rect& window,
                                        const ChromaKey& key);

// Reference implementation, one pixel at a time. `window` must lie inside the frame.
WindowMoments windowMomentsScalar(const FrameView& frame, const Rect& window,
                                  const ChromaKey& key);

// Keyed weights of every pixel of `window` into out[row * out_stride + col] (row, col relative
// to the window). Used by re-acquisition and by the preview overlay; not on the fast path.
void keyWindow(const FrameView& frame, const Rect& window, const ChromaKey& key, float* out,
               int out_stride);

struct ChromaKernels {
    const char* name = "scalar";
    MomentsKernel moments = &windowMomentsScalar;
};

// Every kernel this build has that this CPU can run, the scalar reference first, then the
// vectorised ones in order of preference (sse4.1, avx2 on x86-64; neon on aarch64). The CPU is
// probed once; the entries live for the whole program, so pointers to them stay valid.
std::span<const ChromaKernels> availableChromaKernels();

// The kernels picked for this CPU (chosen once, on first use): the last available one, unless
// the environment variable FACEBOX_KERNEL names another (scalar, sse4.1, avx2 or neon), for
// benchmarks and debugging. Throws std::runtime_error if that kernel is unknown or unavailable.
const ChromaKernels& activeChromaKernels();

}  // namespace facebox
