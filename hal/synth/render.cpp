// Synthetic frame renderer (see render.hpp).
//
// The face is drawn in "reference" pixels of a 1280x720 helmet-camera frame (face centred,
// ~560 px wide, ~660 px tall, the default layout's framing) and mapped to the frame size.
// Light comes mostly from the front (helmet rigs carry an LED beside the lens), a little from
// above left. Nothing in the background may key as blue or green: skin, lips, brows and the
// room are all warm or neutral, far below the keys' low thresholds even with noise.
#include "hal/synth/render.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "hal/synth/random.hpp"

namespace facebox::synth {
namespace {

constexpr float kRefWidth = 1280.0F;
constexpr float kRefHeight = 720.0F;
constexpr float kCx = 640.0F;
constexpr float kFaceCy = 365.0F;
constexpr float kFaceA = 280.0F;  // half width
constexpr float kFaceB = 330.0F;  // half height
constexpr float kMouthY = 545.0F;
constexpr std::size_t kNoiseBits = 22;
constexpr std::size_t kNoiseSize = std::size_t{1} << kNoiseBits;
constexpr int kSuper = 8;  // supersampling per axis on dot edge pixels

const Rgb kSkin{205.0F, 150.0F, 125.0F};
const Rgb kRoom{48.0F, 40.0F, 36.0F};
const Rgb kBrowHair{70.0F, 50.0F, 40.0F};
const Rgb kLip{180.0F, 98.0F, 92.0F};
const Rgb kSclera{235.0F, 228.0F, 222.0F};
const Rgb kIris{95.0F, 65.0F, 45.0F};
const Rgb kDark{40.0F, 25.0F, 22.0F};
const Rgb kPupil{22.0F, 16.0F, 16.0F};
const Rgb kSpecular{250.0F, 250.0F, 245.0F};
// An eye's box around its centre, reference px: the lids' reach (wide open, looking up, with
// the lashes) and the corners, with a margin.
constexpr float kEyeBoxHalfWidth = 46.0F;
constexpr float kEyeBoxAbove = 34.0F;
constexpr float kEyeBoxBelow = 22.0F;

float sq(float v) { return v * v; }
float smooth01(float v) { return std::clamp(v, 0.0F, 1.0F); }

Rgb mix(Rgb a, Rgb b, float t) {
    return {a.r + (b.r - a.r) * t, a.g + (b.g - a.g) * t, a.b + (b.b - a.b) * t};
}
Rgb scale(Rgb a, float s) { return {a.r * s, a.g * s, a.b * s}; }

// BT.601 limited range from sRGB 0..255.
float lumaOf(Rgb c) { return 16.0F + (65.481F * c.r + 128.553F * c.g + 24.966F * c.b) / 255.0F; }
float cbOf(Rgb c) { return 128.0F + (-37.797F * c.r - 74.203F * c.g + 112.0F * c.b) / 255.0F; }
float crOf(Rgb c) { return 128.0F + (112.0F * c.r - 93.786F * c.g - 18.214F * c.b) / 255.0F; }
std::uint8_t toByte(float v) {
    return static_cast<std::uint8_t>(std::clamp(std::lround(v), 0L, 255L));
}

// One YUYV pixel pair at byte `at`: p0 (even pixel) and p1, chroma from [1 2 1] / 4 over
// left, p0, p1, plus the noise table's samples at offset + at (none if the table is empty).
void storePair(std::span<std::uint8_t> dst, std::size_t at, Rgb left, Rgb p0, Rgb p1,
               const std::vector<std::int8_t>& noise, std::size_t offset) {
    const Rgb c = mix(mix(left, p1, 0.5F), p0, 0.5F);
    const float values[4] = {lumaOf(p0), cbOf(c), lumaOf(p1), crOf(c)};
    for (std::size_t b = 0; b < 4; ++b) {
        int v = toByte(values[b]);
        if (!noise.empty()) v += noise[(offset + at + b) & (kNoiseSize - 1)];
        dst[at + b] = static_cast<std::uint8_t>(std::clamp(v, 0, 255));
    }
}

// Low-contrast skin mottling: a few random plane waves (wavelengths 25..140 ref px).
struct Texture {
    struct Wave {
        float kx, ky, phase, amp;
    };
    Wave waves[6];
    explicit Texture(std::uint64_t seed) {
        Rng rng(seed);
        for (Wave& w : waves) {
            const double angle = rng.uniform(0.0, 6.283185307179586);
            const double k = 6.283185307179586 / rng.uniform(25.0, 140.0);
            w = {static_cast<float>(k * std::cos(angle)), static_cast<float>(k * std::sin(angle)),
                 static_cast<float>(rng.uniform(0.0, 6.283185307179586)),
                 static_cast<float>(rng.uniform(0.004, 0.01))};
        }
    }
    [[nodiscard]] float at(float x, float y) const {
        float v = 1.0F;
        for (const Wave& w : waves) v += w.amp * std::sin(w.kx * x + w.ky * y + w.phase);
        return v;
    }
};

// Half width of the face outline at row y (0 outside): an ellipse, narrower towards the chin.
float faceHalfWidth(float y) {
    const float ny = (y - kFaceCy) / kFaceB;
    if (std::abs(ny) >= 1.0F) return 0.0F;
    const float taper = ny > 0.0F ? 1.0F - 0.15F * ny * ny : 1.0F;
    return kFaceA * std::sqrt(1.0F - ny * ny) * taper;
}

// Illumination of the face at (x, y): a flattened ellipsoid lit from the front.
float faceLight(float x, float y) {
    const float nx = 0.6F * (x - kCx) / kFaceA;
    const float ny = 0.6F * (y - kFaceCy) / kFaceB;
    const float nz = std::sqrt(std::max(0.0F, 1.0F - nx * nx - ny * ny));
    const float lambert = std::max(0.0F, -0.15F * nx - 0.25F * ny + 0.956F * nz);
    float light = 0.25F + 0.8F * lambert;
    const float dx = x - kCx;
    // Nose ridge highlight, shadow under the nose tip, eye sockets.
    if (y > 290.0F && y < 415.0F) light += 0.06F * std::exp(-sq(dx / 16.0F) / 2.0F);
    light *= 1.0F - 0.15F * std::exp(-sq((y - 442.0F) / 8.0F) / 2.0F) *
                        smooth01((45.0F - std::abs(dx)) / 10.0F);
    const float socket = sq((std::abs(dx) - 110.0F) / 70.0F) + sq((y - 292.0F) / 40.0F);
    light *= 1.0F - 0.18F * std::exp(-socket);
    return light;
}

Rgb brows(Rgb skin, float x, float y, float light) {
    const float dx = std::abs(x - kCx);
    if (dx < 45.0F || dx > 185.0F) return skin;
    // Centre line through inner (52, 232), mid (110, 222), outer (170, 238), just under the
    // brow dots, which are painted on the upper edge of the hair.
    const float t = (dx - 110.0F) / 60.0F;
    const float centre = 222.0F + 12.0F * t * t + 2.0F * t;
    const float half = 7.0F - 2.0F * std::clamp((dx - 52.0F) / 118.0F, 0.0F, 1.0F);
    const float a = smooth01((half - std::abs(y - centre)) / 2.0F) *
                    smooth01((dx - 45.0F) / 8.0F) * smooth01((185.0F - dx) / 8.0F);
    return mix(skin, scale(kBrowHair, light), 0.8F * a);
}

Rgb noseAndLips(Rgb skin, float x, float y, float light) {
    const float dx = x - kCx;
    const float nostril = sq((std::abs(dx) - 20.0F) / 9.0F) + sq((y - 430.0F) / 5.0F);
    Rgb c = mix(skin, scale(Rgb{90.0F, 55.0F, 50.0F}, light), 0.8F * smooth01((1.2F - nostril) / 0.4F));
    const float across = 1.0F - sq(dx / 96.0F);
    if (across <= 0.0F) return c;
    const float top = kMouthY - (2.0F + 24.0F * std::sqrt(across));
    const float bottom = kMouthY + 32.0F * std::sqrt(across);
    const float lip = smooth01((y - top) / 2.0F) * smooth01((bottom - y) / 2.0F) *
                      smooth01(across * 12.0F);
    c = mix(c, scale(kLip, light), 0.85F * lip);
    const float line = smooth01(1.5F - std::abs(y - kMouthY)) * smooth01(across * 8.0F);
    return mix(c, scale(Rgb{70.0F, 35.0F, 35.0F}, light), line);
}

struct Shaded {
    Rgb rgb;
    float light;
};

// One background pixel at reference coordinates (x, y), before the vignette.
Shaded backgroundAt(float x, float y, const Texture& texture) {
    const float dx = x - kCx;
    Shaded out{scale(kRoom, 0.8F + 0.2F * (1.0F - y / kRefHeight)), 0.35F};
    // The neck, in the jaw's shadow, where the chin travels when the jaw opens.
    const float neck_half = 150.0F + 0.3F * std::max(0.0F, y - 600.0F);
    if (y > 560.0F && std::abs(dx) < neck_half + 2.0F) {
        const float a = smooth01((neck_half - std::abs(dx)) / 2.0F);
        out.light = 0.35F + (0.45F - 0.35F) * a;
        out.rgb = mix(out.rgb, scale(kSkin, 0.45F * texture.at(x, y)), a);
    }
    const float half = faceHalfWidth(y);
    if (half <= 0.0F) return out;
    const float a = smooth01((half - std::abs(dx)) / 3.0F);
    if (a <= 0.0F) return out;
    const float light = faceLight(x, y);
    Rgb face = scale(kSkin, light * texture.at(x, y));
    face = brows(face, x, y, light);  // the eyes go on afterwards (Renderer::eyePixel)
    face = noseAndLips(face, x, y, light);
    out.rgb = mix(out.rgb, face, a);
    out.light = out.light + (light - out.light) * a;
    return out;
}

}  // namespace

Renderer::Renderer(const RenderOptions& options, std::vector<MarkerColor> colors)
    : width_(options.width),
      height_(options.height),
      sx_(kRefWidth / static_cast<float>(options.width)),
      sy_(kRefHeight / static_cast<float>(options.height)),
      eye_highlight_(options.eye_highlight),
      noise_sigma_(options.noise_sigma),
      radius_(static_cast<float>(options.dot_radius)),
      colors_(std::move(colors)) {
    buildBackground(options.seed);
    buildNoise(options.seed);
}

void Renderer::buildBackground(std::uint64_t seed) {
    const std::size_t pixels = static_cast<std::size_t>(width_) * height_;
    bg_rgb_.resize(pixels * 3);
    light_.resize(pixels);
    bg_yuyv_.resize(pixels * 2);
    const Texture texture(mix64(seed ^ 0x7E57ULL));
    const float sx = kRefWidth / static_cast<float>(width_);
    const float sy = kRefHeight / static_cast<float>(height_);
    for (int row = 0; row < height_; ++row) {
        for (int col = 0; col < width_; ++col) {
            const float x = static_cast<float>(col) * sx;
            const float y = static_cast<float>(row) * sy;
            // Lens vignette, relative to the frame.
            const float vx = (x - kRefWidth / 2.0F) / (kRefWidth / 2.0F);
            const float vy = (y - kRefHeight / 2.0F) / (kRefHeight / 2.0F);
            const float vignette = 1.0F - 0.15F * (vx * vx + vy * vy);
            const Shaded s = backgroundAt(x, y, texture);
            const std::size_t i = static_cast<std::size_t>(row) * width_ + col;
            bg_rgb_[i * 3 + 0] = s.rgb.r * vignette;
            bg_rgb_[i * 3 + 1] = s.rgb.g * vignette;
            bg_rgb_[i * 3 + 2] = s.rgb.b * vignette;
            light_[i] = s.light * vignette;
        }
    }
    buildEyeBoxes();
    for (std::size_t i = 0; i < pixels; i += 2) {
        const auto rgb = [&](std::size_t k) { return Rgb{bg_rgb_[k * 3], bg_rgb_[k * 3 + 1], bg_rgb_[k * 3 + 2]}; };
        const Rgb a = rgb(i);
        const Rgb b = rgb(i + 1);
        const Rgb left = i % static_cast<std::size_t>(width_) == 0 ? a : rgb(i - 1);
        const Rgb m = mix(mix(left, b, 0.5F), a, 0.5F);  // chroma co-sited with pixel i
        std::uint8_t* p = &bg_yuyv_[i * 2];
        p[0] = toByte(lumaOf(a));
        p[1] = toByte(cbOf(m));
        p[2] = toByte(lumaOf(b));
        p[3] = toByte(crOf(m));
    }
}

void Renderer::buildNoise(std::uint64_t seed) {
    if (noise_sigma_ <= 0.0) return;
    noise_.resize(kNoiseSize);
    Rng rng(mix64(seed ^ 0x4E015EULL));
    for (std::int8_t& n : noise_) {
        const double v = std::round(noise_sigma_ * rng.gaussian());
        n = static_cast<std::int8_t>(std::clamp(v, -127.0, 127.0));
    }
}

std::size_t Renderer::noiseOffset(std::uint64_t key) const {
    return static_cast<std::size_t>(mix64(key * 0x9E3779B97F4A7C15ULL + 0x5EEDULL)) &
           (kNoiseSize - 1);
}

void Renderer::copyWithNoise(std::size_t offset, std::span<std::uint8_t> dst) const {
    const std::size_t n = bg_yuyv_.size();
    if (noise_.empty()) {
        std::memcpy(dst.data(), bg_yuyv_.data(), n);
        return;
    }
    // Contiguous runs of the table (it wraps at most once per frame), so the loop vectorises.
    std::size_t done = 0;
    while (done < n) {
        const std::size_t start = (offset + done) & (kNoiseSize - 1);
        const std::size_t run = std::min(n - done, kNoiseSize - start);
        const std::uint8_t* src = bg_yuyv_.data() + done;
        const std::int8_t* noise = noise_.data() + start;
        std::uint8_t* out = dst.data() + done;
        for (std::size_t i = 0; i < run; ++i) {
            const int v = static_cast<int>(src[i]) + static_cast<int>(noise[i]);
            out[i] = static_cast<std::uint8_t>(v < 0 ? 0 : (v > 255 ? 255 : v));
        }
        done += run;
    }
}

Renderer::Box Renderer::dotBox(Vec2 c) const {
    const float reach = radius_ + 1.0F;
    Box b{static_cast<int>(std::floor(c.x - reach)), static_cast<int>(std::floor(c.y - reach)),
          static_cast<int>(std::ceil(c.x + reach)) + 1, static_cast<int>(std::ceil(c.y + reach)) + 1};
    b.x0 = std::clamp(b.x0 & ~1, 0, width_);
    b.x1 = std::clamp((b.x1 + 1) & ~1, 0, width_);
    b.y0 = std::clamp(b.y0, 0, height_);
    b.y1 = std::clamp(b.y1, 0, height_);
    return b;
}

float Renderer::coverage(Vec2 c, int x, int y) const {
    const float dx = static_cast<float>(x) - c.x;
    const float dy = static_cast<float>(y) - c.y;
    const float d = std::sqrt(dx * dx + dy * dy);
    if (d <= radius_ - 0.75F) return 1.0F;  // the pixel square lies wholly inside
    if (d >= radius_ + 0.75F) return 0.0F;
    // Edge pixel: count samples at the centres of an 8x8 grid over the pixel square.
    const float r2 = radius_ * radius_;
    int inside = 0;
    for (int j = 0; j < kSuper; ++j) {
        const float sy = dy + (static_cast<float>(j) + 0.5F) / kSuper - 0.5F;
        for (int i = 0; i < kSuper; ++i) {
            const float sx = dx + (static_cast<float>(i) + 0.5F) / kSuper - 0.5F;
            inside += sx * sx + sy * sy < r2 ? 1 : 0;
        }
    }
    return static_cast<float>(inside) / (kSuper * kSuper);
}

Rgb Renderer::pixelAt(int x, int y, std::span<const Vec2> centres,
                      std::span<const std::size_t> near, std::span<const Rgb> paint,
                      const EyePair& eyes) const {
    Rgb px = baseAt(x, y, eyes);
    for (std::size_t n = 0; n < near.size(); ++n) {
        const float c = coverage(centres[near[n]], x, y);
        if (c > 0.0F) px = mix(px, paint[n], c);
    }
    return px;
}

void Renderer::drawDot(std::size_t index, std::span<const Vec2> centres,
                       std::span<const Box> boxes, const EyePair& eyes, std::size_t offset,
                       std::span<std::uint8_t> dst) const {
    const Box& box = boxes[index];
    // Dots whose boxes overlap this one, composited in layout order, so every pixel comes
    // out the same whichever box writes it.
    std::size_t near[16];
    std::size_t count = 0;
    for (std::size_t k = 0; k < boxes.size() && count < 16; ++k) {
        const Box& o = boxes[k];
        if (o.x0 < box.x1 && box.x0 < o.x1 && o.y0 < box.y1 && box.y0 < o.y1) near[count++] = k;
    }
    // Each dot is lit as a whole by the light at its centre: 5 mm of paint does not straddle
    // a shadow edge, and a brightness step inside it would shift its centroid.
    Rgb paint[16];
    for (std::size_t n = 0; n < count; ++n) {
        const Vec2 c = centres[near[n]];
        const int cx = std::clamp(static_cast<int>(std::lround(c.x)), 0, width_ - 1);
        const int cy = std::clamp(static_cast<int>(std::lround(c.y)), 0, height_ - 1);
        const Rgb base = colors_[near[n]] == MarkerColor::Blue ? kBluePaint : kGreenPaint;
        paint[n] = scale(base, light_[static_cast<std::size_t>(cy) * width_ + cx]);
    }
    const std::span<const std::size_t> nears(near, count);
    const std::span<const Rgb> paints(paint, count);
    for (int y = box.y0; y < box.y1; ++y) {
        // Chroma sample k sits on pixel 2k: [1 2 1] / 4 over pixels 2k-1, 2k, 2k+1.
        Rgb left = pixelAt(box.x0 > 0 ? box.x0 - 1 : 0, y, centres, nears, paints, eyes);
        for (int x = box.x0; x < box.x1; x += 2) {
            const Rgb p0 = pixelAt(x, y, centres, nears, paints, eyes);
            const Rgb p1 = pixelAt(x + 1, y, centres, nears, paints, eyes);
            storePair(dst, (static_cast<std::size_t>(y) * width_ + x) * 2, left, p0, p1, noise_,
                      offset);
            left = p1;
        }
    }
}

void Renderer::render(std::span<const Vec2> centres, std::uint64_t noise_key,
                      std::span<std::uint8_t> dst) const {
    render(centres, EyePair{}, noise_key, dst);
}

void Renderer::render(std::span<const Vec2> centres, const EyePair& eyes, std::uint64_t noise_key,
                      std::span<std::uint8_t> dst) const {
    const std::size_t offset = noise_.empty() ? 0 : noiseOffset(noise_key);
    copyWithNoise(offset, dst);
    // Eyes first: a dot drawn over an eye box (an eyelid dot) composites over the moved eye.
    for (int side = 0; side < 2; ++side) drawEye(eyes_[side], eyes.eye[side], offset, dst);
    const std::size_t n = std::min(centres.size(), colors_.size());
    std::vector<Box> boxes(n);
    for (std::size_t i = 0; i < n; ++i) boxes[i] = dotBox(centres[i]);
    for (std::size_t i = 0; i < n; ++i) {
        if (!boxes[i].empty()) drawDot(i, centres.first(n), boxes, eyes, offset, dst);
    }
}

void Renderer::buildEyeBoxes() {
    for (int side = 0; side < 2; ++side) {
        EyeBox& e = eyes_[side];
        e.geometry = eyeGeometry(static_cast<EyeSide>(side));
        const Vec2 c = e.geometry.centre;
        Box b{static_cast<int>(std::floor((c.x - kEyeBoxHalfWidth) / sx_)),
              static_cast<int>(std::floor((c.y - kEyeBoxAbove) / sy_)),
              static_cast<int>(std::ceil((c.x + kEyeBoxHalfWidth) / sx_)) + 1,
              static_cast<int>(std::ceil((c.y + kEyeBoxBelow) / sy_)) + 1};
        b.x0 = std::clamp(b.x0 & ~1, 0, width_);
        b.x1 = std::clamp((b.x1 + 1) & ~1, 0, width_);
        b.y0 = std::clamp(b.y0, 0, height_);
        b.y1 = std::clamp(b.y1, 0, height_);
        if (b.empty()) b = {0, 0, 0, 0};
        e.box = b;
        const int w = b.x1 - b.x0;
        e.skin.resize(static_cast<std::size_t>(w) * (b.y1 - b.y0) * 3);
        e.profile.resize(static_cast<std::size_t>(w));
        for (int x = b.x0; x < b.x1; ++x) {
            e.profile[static_cast<std::size_t>(x - b.x0)] =
                lidProfile(e.geometry, static_cast<float>(x) * sx_);
        }
        for (int y = b.y0; y < b.y1; ++y) {
            for (int x = b.x0; x < b.x1; ++x) {
                const std::size_t i = static_cast<std::size_t>(y) * width_ + x;
                const std::size_t k = (static_cast<std::size_t>(y - b.y0) * w + (x - b.x0)) * 3;
                for (int ch = 0; ch < 3; ++ch) e.skin[k + ch] = bg_rgb_[i * 3 + ch];
            }
        }
    }
    // The background shows the eyes open, looking ahead.
    for (const EyeBox& e : eyes_) {
        const EyePose pose = eyePose(e, EyeState{});
        for (int y = e.box.y0; y < e.box.y1; ++y) {
            for (int x = e.box.x0; x < e.box.x1; ++x) {
                const Rgb p = eyePixel(e, pose, x, y);
                const std::size_t i = static_cast<std::size_t>(y) * width_ + x;
                bg_rgb_[i * 3 + 0] = p.r;
                bg_rgb_[i * 3 + 1] = p.g;
                bg_rgb_[i * 3 + 2] = p.b;
            }
        }
    }
}

// Everything is in reference pixels and lit by the light at the pixel (light_, vignetted like
// the skin), so an eye at rest looks like the face around it. Edges are anti-aliased over one
// reference pixel; the iris and pupil are flat discs on the limbus plane (eyes.hpp), found by
// intersecting the pixel's (orthographic) ray with that plane.
Renderer::EyePose Renderer::eyePose(const EyeBox& e, const EyeState& s) const {
    const EyeGeometry& g = e.geometry;
    EyePose p;
    p.shape = eyeShape(g, s);
    p.gx = std::sin(s.yaw) * std::cos(s.pitch);
    p.gy = -std::sin(s.pitch);
    p.gz = std::cos(s.yaw) * std::cos(s.pitch);
    p.depth = std::sqrt(g.ball * g.ball - g.iris * g.iris);
    // The helmet light's reflection on the cornea: it moves half as far as the pupil.
    p.hx = 0.5F * (p.shape.pupil.x - g.centre.x) - 2.5F;
    p.hy = 0.5F * (p.shape.pupil.y - g.centre.y) - 3.0F;
    return p;
}

Rgb Renderer::eyePixel(const EyeBox& e, const EyePose& p, int x, int y) const {
    const EyeGeometry& g = e.geometry;
    const int w = e.box.x1 - e.box.x0;
    const std::size_t k = (static_cast<std::size_t>(y - e.box.y0) * w + (x - e.box.x0)) * 3;
    const Rgb skin{e.skin[k], e.skin[k + 1], e.skin[k + 2]};
    const float profile = e.profile[static_cast<std::size_t>(x - e.box.x0)];
    if (profile <= 0.0F) return skin;
    const float ry = static_cast<float>(y) * sy_;
    const float corner = g.centre.y + g.corner_drop;
    const float up = corner + (p.shape.upper_y - corner) * profile;
    const float lo = corner + (p.shape.lower_y - corner) * profile;
    // Above the lashes or below the lower lid's line: skin (most of the box).
    if (ry < up - kLashHeight - 0.5F || ry > lo + 1.5F) return skin;
    const float lv = light_[static_cast<std::size_t>(y) * width_ + x];
    const float dx = static_cast<float>(x) * sx_ - g.centre.x;
    const float dy = ry - g.centre.y;
    const float u = dx / g.half_width;
    Rgb c = skin;
    const float open = std::clamp(std::min({ry - up + 0.5F, lo - ry + 0.5F, lo - up}), 0.0F, 1.0F);
    if (open > 0.0F) {
        // Sclera darker toward the corners and in the upper lid's shadow.
        const float shade = (0.88F + 0.12F * (1.0F - u * u)) *
                            (1.0F - 0.15F * std::exp(-std::max(0.0F, ry - up) / 1.5F));
        Rgb ball = scale(kSclera, lv * shade);
        const float z = (p.depth - p.gx * dx - p.gy * dy) / p.gz;
        const float qx = dx - p.depth * p.gx;
        const float qy = dy - p.depth * p.gy;
        const float qz = z - p.depth * p.gz;
        const float rho = std::sqrt(qx * qx + qy * qy + qz * qz);
        const float ia = smooth01(g.iris - rho + 0.5F);
        if (ia > 0.0F) {
            const float limbal = 1.0F - 0.35F * smooth01((rho - 0.78F * g.iris) / (0.22F * g.iris));
            ball = mix(ball, scale(kIris, lv * shade * limbal), ia);
            ball = mix(ball, scale(kPupil, lv * shade), smooth01(g.pupil - rho + 0.5F));
        }
        const float hd2 = (dx - p.hx) * (dx - p.hx) + (dy - p.hy) * (dy - p.hy);
        if (eye_highlight_ && hd2 < 6.25F) {
            const float ha = 0.95F * smooth01(2.5F - std::sqrt(hd2));
            if (ha > 0.0F) ball = mix(ball, scale(kSpecular, std::min(1.0F, 0.4F + lv)), ha);
        }
        c = mix(skin, ball, open);
    }
    // Lashes: a dark band on the upper lid just above its edge, thinning toward the corners,
    // and a faint line under the lower lid.
    const float fade = std::max(0.0F, 1.0F - u * u * u * u);
    const float above = up - ry;
    const float lash = 0.85F * fade * smooth01(above + 0.5F) * smooth01(kLashHeight - above + 0.5F);
    if (lash > 0.0F) c = mix(c, scale(kDark, lv), lash);
    const float below = ry - lo;
    const float lower = 0.25F * fade * smooth01(below + 0.5F) * smooth01(1.0F - below + 0.5F);
    if (lower > 0.0F) c = mix(c, scale(kDark, lv), lower);
    return c;
}

Rgb Renderer::baseAt(int x, int y, const EyePair& eyes) const {
    for (int side = 0; side < 2; ++side) {
        const EyeBox& e = eyes_[side];
        if (x >= e.box.x0 && x < e.box.x1 && y >= e.box.y0 && y < e.box.y1) {
            return eyePixel(e, eyePose(e, eyes.eye[side]), x, y);
        }
    }
    const std::size_t i = static_cast<std::size_t>(y) * width_ + x;
    return {bg_rgb_[i * 3], bg_rgb_[i * 3 + 1], bg_rgb_[i * 3 + 2]};
}

void Renderer::drawEye(const EyeBox& e, const EyeState& s, std::size_t offset,
                       std::span<std::uint8_t> dst) const {
    if (e.box.empty()) return;
    const EyePose pose = eyePose(e, s);
    for (int y = e.box.y0; y < e.box.y1; ++y) {
        // Chroma sample k sits on pixel 2k: [1 2 1] / 4 over pixels 2k-1, 2k, 2k+1. The pixel
        // left of the box is skin, which no eye state changes.
        Rgb left;
        {
            const int xl = e.box.x0 > 0 ? e.box.x0 - 1 : 0;
            const std::size_t i = static_cast<std::size_t>(y) * width_ + xl;
            left = xl < e.box.x0 ? Rgb{bg_rgb_[i * 3], bg_rgb_[i * 3 + 1], bg_rgb_[i * 3 + 2]}
                                 : eyePixel(e, pose, xl, y);
        }
        for (int x = e.box.x0; x < e.box.x1; x += 2) {
            const Rgb p0 = eyePixel(e, pose, x, y);
            const Rgb p1 = eyePixel(e, pose, x + 1, y);
            storePair(dst, (static_cast<std::size_t>(y) * width_ + x) * 2, left, p0, p1, noise_,
                      offset);
            left = p1;
        }
    }
}

EyeTruth Renderer::eyeTruth(EyeSide side, const EyeState& state) const {
    const EyeGeometry& g = eyes_[static_cast<int>(side)].geometry;
    const EyeShape shape = eyeShape(g, state);
    EyeTruth t;
    t.pupil = {shape.pupil.x / sx_, shape.pupil.y / sy_};
    t.upper_lid = upperLidAt(g, shape, shape.pupil.x) / sy_;
    t.lower_lid = lowerLidAt(g, shape, shape.pupil.x) / sy_;
    t.upper_lash = t.upper_lid - kLashHeight / sy_;
    return t;
}

Rect Renderer::eyeBox(EyeSide side) const {
    const Box& b = eyes_[static_cast<int>(side)].box;
    return {b.x0, b.y0, b.x1, b.y1};
}

}  // namespace facebox::synth
