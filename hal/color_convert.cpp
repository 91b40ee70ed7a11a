// BGR -> YUYV (BT.601 limited range) for sources that decode to RGB (OpenCV video files and
// image sequences), so the pipeline sees every source in a camera's format.
#include <algorithm>
#include <cstdint>

#include "hal/frame_source.hpp"

namespace facebox {
namespace {

inline std::uint8_t clampByte(double v) {
    return static_cast<std::uint8_t>(std::clamp(v + 0.5, 0.0, 255.0));
}

}  // namespace

void bgrToYuyv(const std::uint8_t* bgr, int bgr_stride, int width, int height,
               std::uint8_t* dst) {
    for (int y = 0; y < height; ++y) {
        const std::uint8_t* s = bgr + static_cast<std::ptrdiff_t>(y) * bgr_stride;
        std::uint8_t* d = dst + static_cast<std::ptrdiff_t>(y) * width * 2;
        for (int x = 0; x + 1 < width; x += 2, s += 6, d += 4) {
            const double b0 = s[0], g0 = s[1], r0 = s[2], b1 = s[3], g1 = s[4], r1 = s[5];
            // Chroma co-sited with the even pixel: [1 2 1] / 4 around it (BT.601 siting, what
            // the tracker's interpolation assumes).
            const std::uint8_t* p = x > 0 ? s - 3 : s;
            const double r = 0.25 * (p[2] + 2.0 * r0 + r1);
            const double g = 0.25 * (p[1] + 2.0 * g0 + g1);
            const double b = 0.25 * (p[0] + 2.0 * b0 + b1);
            d[0] = clampByte(16.0 + 0.256788 * r0 + 0.504129 * g0 + 0.097906 * b0);
            d[1] = clampByte(128.0 - 0.148223 * r - 0.290993 * g + 0.439216 * b);
            d[2] = clampByte(16.0 + 0.256788 * r1 + 0.504129 * g1 + 0.097906 * b1);
            d[3] = clampByte(128.0 + 0.439216 * r - 0.367788 * g - 0.071427 * b);
        }
    }
}

}  // namespace facebox
