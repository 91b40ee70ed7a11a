// Test footage independent of hal/synth: flat skin-coloured YUYV frames with anti-aliased
// dots (16x16 supersampling per pixel), BT.601 limited range, chroma co-sited with the even
// pixel ([1 2 1]/4 filter centred on it), as the tracker assumes.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "pipeline/types.hpp"

namespace facebox::testing {

// A YUYV frame held in `pixels` (width * height * 2 bytes), as the camera delivers it; frame
// `sequence` at 30 fps.
inline FrameView yuyvView(const std::vector<std::uint8_t>& pixels, int width, int height,
                          std::uint64_t sequence = 0) {
    FrameView f;
    f.format = PixelFormat::Yuyv;
    f.width = width;
    f.height = height;
    f.plane[0] = pixels.data();
    f.stride[0] = width * 2;
    f.sequence = sequence;
    f.timestamp_ns = static_cast<std::int64_t>(sequence) * 33'333'333;
    return f;
}

struct Rgb {
    double r, g, b;
};
inline constexpr Rgb kSkin{205, 150, 125};
inline constexpr Rgb kBluePaint{35, 70, 190};
inline constexpr Rgb kGreenPaint{40, 160, 70};

struct Dot {
    Vec2 centre;
    double radius;
    Rgb color;
};

class TestFrame {
public:
    TestFrame(int w, int h) : w_(w), h_(h), rgb_(static_cast<std::size_t>(w) * h, kSkin),
                              yuyv_(static_cast<std::size_t>(w) * h * 2) {}

    void clear(Rgb c = kSkin) { std::fill(rgb_.begin(), rgb_.end(), c); }

    void draw(const Dot& d) {
        const int x0 = std::max(0, static_cast<int>(std::floor(d.centre.x - d.radius - 1)));
        const int x1 = std::min(w_ - 1, static_cast<int>(std::ceil(d.centre.x + d.radius + 1)));
        const int y0 = std::max(0, static_cast<int>(std::floor(d.centre.y - d.radius - 1)));
        const int y1 = std::min(h_ - 1, static_cast<int>(std::ceil(d.centre.y + d.radius + 1)));
        for (int y = y0; y <= y1; ++y) {
            for (int x = x0; x <= x1; ++x) {
                int inside = 0;
                for (int sy = 0; sy < 16; ++sy) {
                    for (int sx = 0; sx < 16; ++sx) {
                        const double px = x - 0.5 + (sx + 0.5) / 16.0 - d.centre.x;
                        const double py = y - 0.5 + (sy + 0.5) / 16.0 - d.centre.y;
                        inside += (px * px + py * py <= d.radius * d.radius) ? 1 : 0;
                    }
                }
                const double a = inside / 256.0;
                Rgb& p = rgb_[static_cast<std::size_t>(y) * w_ + x];
                p = Rgb{p.r + a * (d.color.r - p.r), p.g + a * (d.color.g - p.g),
                        p.b + a * (d.color.b - p.b)};
            }
        }
    }

    // BT.601 limited range, chroma averaged per pair.
    FrameView view(std::uint64_t seq = 0) {
        auto byte = [](double v) {
            return static_cast<std::uint8_t>(std::clamp(std::lround(v), 0L, 255L));
        };
        for (int y = 0; y < h_; ++y) {
            for (int x = 0; x < w_; x += 2) {
                const Rgb& a = rgb_[static_cast<std::size_t>(y) * w_ + x];
                const Rgb& b = rgb_[static_cast<std::size_t>(y) * w_ + x + 1];
                const Rgb& p = rgb_[static_cast<std::size_t>(y) * w_ + (x > 0 ? x - 1 : x)];
                const double r = (p.r + 2 * a.r + b.r) / 4, g = (p.g + 2 * a.g + b.g) / 4,
                             bl = (p.b + 2 * a.b + b.b) / 4;
                std::uint8_t* d = &yuyv_[(static_cast<std::size_t>(y) * w_ + x) * 2];
                d[0] = byte(16 + (65.481 * a.r + 128.553 * a.g + 24.966 * a.b) / 255.0);
                d[1] = byte(128 + (-37.797 * r - 74.203 * g + 112.0 * bl) / 255.0);
                d[2] = byte(16 + (65.481 * b.r + 128.553 * b.g + 24.966 * b.b) / 255.0);
                d[3] = byte(128 + (112.0 * r - 93.786 * g - 18.214 * bl) / 255.0);
            }
        }
        FrameView f;
        f.format = PixelFormat::Yuyv;
        f.width = w_;
        f.height = h_;
        f.plane[0] = yuyv_.data();
        f.stride[0] = w_ * 2;
        f.sequence = seq;
        f.timestamp_ns = static_cast<std::int64_t>(seq) * 33'333'333;
        return f;
    }

    std::vector<std::uint8_t>& yuyv() { return yuyv_; }
    [[nodiscard]] int width() const { return w_; }
    [[nodiscard]] int height() const { return h_; }

private:
    int w_, h_;
    std::vector<Rgb> rgb_;
    std::vector<std::uint8_t> yuyv_;
};

}  // namespace facebox::testing
