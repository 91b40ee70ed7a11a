// Renders synthetic helmet-camera frames: painted blue/green dots on a shaded face, as YUYV.
// The eyes move (hal/synth/eyes.hpp): each frame re-composites the two eye boxes for the
// frame's eye state, like the dots.
//
// Cost matters: the demo camera renders live at 30 fps on a Raspberry Pi. So everything that
// does not move is done once, at construction: the face (skin, shading, eyes, brows, lips,
// vignette) is rendered in float RGB and converted to YUYV, and a table of 2^22 Gaussian noise
// samples is drawn. Per frame: one pass that copies the background and adds noise from the
// table at a per-frame pseudo-random offset, then only the dots' bounding boxes are
// re-composited (8x8 supersampled edge coverage, so the dots' centroids sit exactly on the
// requested centres) and re-converted, and so are the two eye boxes (about 92x56 px each at
// 1280x720; the skin under them is kept from construction).
//
// Colour: BT.601 limited range (Y 16..235, Cb/Cr 16..240). Chroma is co-sited with the even
// pixel, as in BT.601 / MPEG-2 4:2:2 and as the chroma key and bgrToYuyv assume: sample k is the
// [1 2 1] / 4 filter of pixels 2k-1, 2k, 2k+1. Pixel (col, row)'s centre is at (col, row)
// (pipeline/types.hpp).
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "hal/synth/eyes.hpp"
#include "pipeline/types.hpp"

namespace facebox::synth {

struct RenderOptions {
    int width = 1280;
    int height = 720;
    std::uint64_t seed = 1;
    double noise_sigma = 3.0;  // per byte, 8-bit units
    double dot_radius = 5.0;   // pixels in this frame (already scaled to the frame size)
    bool eye_highlight = true;  // the corneal reflection of the helmet light on each eye
};

// Paint colours, sRGB 0..255 as they look under full light.
struct Rgb {
    float r = 0.0F;
    float g = 0.0F;
    float b = 0.0F;
};
inline constexpr Rgb kBluePaint{35.0F, 70.0F, 190.0F};    // blue eyeliner
inline constexpr Rgb kGreenPaint{40.0F, 160.0F, 70.0F};   // green face paint

class Renderer {
public:
    Renderer(const RenderOptions& options, std::vector<MarkerColor> colors);

    // Renders one frame: dots at `centres` (one per colour given at construction) into dst
    // (width * height * 2 bytes). `noise_key` picks the noise (same key, same noise).
    void render(std::span<const Vec2> centres, std::uint64_t noise_key,
                std::span<std::uint8_t> dst) const;
    // The same with the eyes in `eyes` (the other overload: open, looking ahead).
    void render(std::span<const Vec2> centres, const EyePair& eyes, std::uint64_t noise_key,
                std::span<std::uint8_t> dst) const;

    // Ground truth of an eye in a state, in frame pixels.
    [[nodiscard]] EyeTruth eyeTruth(EyeSide side, const EyeState& state) const;
    // The box re-composited per frame for an eye (frame pixels): everything the eye's state
    // changes lies inside it.
    [[nodiscard]] Rect eyeBox(EyeSide side) const;

    [[nodiscard]] int width() const { return width_; }
    [[nodiscard]] int height() const { return height_; }
    // The background without noise or dots, eyes open looking ahead (tests, docs).
    [[nodiscard]] std::span<const std::uint8_t> background() const { return bg_yuyv_; }

private:
    struct Box {
        int x0, y0, x1, y1;  // pixels [x0, x1) x [y0, y1), x0 and x1 even
        [[nodiscard]] bool empty() const { return x1 <= x0 || y1 <= y0; }
    };
    void buildBackground(std::uint64_t seed);
    void buildNoise(std::uint64_t seed);
    [[nodiscard]] std::size_t noiseOffset(std::uint64_t key) const;
    void copyWithNoise(std::size_t offset, std::span<std::uint8_t> dst) const;
    [[nodiscard]] Box dotBox(Vec2 c) const;
    void drawDot(std::size_t index, std::span<const Vec2> centres, std::span<const Box> boxes,
                 const EyePair& eyes, std::size_t offset, std::span<std::uint8_t> dst) const;
    [[nodiscard]] float coverage(Vec2 c, int x, int y) const;
    // Pixel (x, y) with the `near` dots (lit as `paint`) composited over the background.
    [[nodiscard]] Rgb pixelAt(int x, int y, std::span<const Vec2> centres,
                              std::span<const std::size_t> near, std::span<const Rgb> paint,
                              const EyePair& eyes) const;

    // One eye's box: the skin under it (vignetted RGB, no eye) and the lids' profile per column.
    struct EyeBox {
        Box box{0, 0, 0, 0};
        EyeGeometry geometry;
        std::vector<float> skin;     // 3 floats per box pixel
        std::vector<float> profile;  // per box column
    };
    void buildEyeBoxes();
    // What a state makes of an eye, worked out once a frame: lids, gaze, highlight.
    struct EyePose {
        EyeShape shape;
        float gx = 0, gy = 0, gz = 1, depth = 0;  // gaze direction, limbus plane's distance
        float hx = 0, hy = 0;                     // highlight centre from the eye's centre
    };
    [[nodiscard]] EyePose eyePose(const EyeBox& box, const EyeState& s) const;
    // The eye composited over the skin at pixel (x, y) of `box`.
    [[nodiscard]] Rgb eyePixel(const EyeBox& box, const EyePose& pose, int x, int y) const;
    // The background pixel (x, y) with the eyes in `eyes`.
    [[nodiscard]] Rgb baseAt(int x, int y, const EyePair& eyes) const;
    void drawEye(const EyeBox& box, const EyeState& s, std::size_t offset,
                 std::span<std::uint8_t> dst) const;

    int width_;
    int height_;
    float sx_;  // reference pixels (1280x720 frame) per pixel
    float sy_;
    bool eye_highlight_;
    EyeBox eyes_[2];  // [0] the actor's left eye (picture right), [1] the right
    double noise_sigma_;
    float radius_;
    std::vector<MarkerColor> colors_;
    std::vector<float> bg_rgb_;    // 3 floats per pixel, 0..255
    std::vector<float> light_;     // illumination per pixel: the paint is lit like the skin
    std::vector<std::uint8_t> bg_yuyv_;
    std::vector<std::int8_t> noise_;  // Gaussian samples, sigma = noise_sigma
};

}  // namespace facebox::synth
