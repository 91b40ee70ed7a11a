// The rig renderer: camera model, z-buffer rasteriser, dots painted on the surface, YUYV out
// (rig_render.hpp). Face Cap by Bannaflak (https://www.bannaflak.com/face-cap).
#include "hal/synth/rig_render.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "hal/synth/random.hpp"
#include "hal/synth/render.hpp"
#include "pipeline/error.hpp"

namespace facebox::synth {
namespace {

constexpr double kDegToRad = 3.141592653589793 / 180.0;
constexpr float kInf = std::numeric_limits<float>::infinity();
constexpr std::size_t kNoiseSize = std::size_t{1} << 22U;
constexpr int kSub = 4;  // dot edge sub-samples per pixel and axis
// Skin as it looks under full light (sRGB 0..255), the dark helmet interior behind the head.
constexpr float kSkin[3] = {214.0F, 162.0F, 138.0F};
constexpr float kBackground[3] = {38.0F, 34.0F, 32.0F};
constexpr float kAmbient = 0.30F;
// Neighbouring pixel centres further apart in depth than this are on different surfaces
// (a lip over the other): the dot's surface point is then not interpolated across them.
constexpr float kDepthStep = 0.004F;

float toByte01(float v) {
    return std::clamp(v, 0.0F, 255.0F);
}

}  // namespace

double RigCamera::fx() const {
    return (width / 2.0) / std::tan(hfov_deg * kDegToRad / 2.0);
}

Eigen::Vector3f RigCamera::position() const {
    const double a = tilt_deg * kDegToRad;
    return target +
           static_cast<float>(distance_m) * Eigen::Vector3f(0.0F, static_cast<float>(std::sin(a)),
                                                            static_cast<float>(std::cos(a)));
}

Eigen::Vector3f RigCamera::toCamera(const Eigen::Vector3f& p) const {
    const Eigen::Vector3f c = position();
    const Eigen::Vector3f z = (target - c).normalized();
    const Eigen::Vector3f x(1.0F, 0.0F, 0.0F);  // no yaw: image right is the subject's left
    const Eigen::Vector3f y = z.cross(x);
    const Eigen::Vector3f d = p - c;
    return {x.dot(d), y.dot(d), z.dot(d)};
}

Vec2 RigCamera::project(const Eigen::Vector3f& cam) const {
    const double xn = cam.x() / cam.z();
    const double yn = cam.y() / cam.z();
    const auto [k1, k2, p1, p2, k3] = lens;
    const double r2 = xn * xn + yn * yn;
    const double radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
    const double xd = xn * radial + 2.0 * p1 * xn * yn + p2 * (r2 + 2.0 * xn * xn);
    const double yd = yn * radial + p1 * (r2 + 2.0 * yn * yn) + 2.0 * p2 * xn * yn;
    const double f = fx();
    double u = f * xd + cx();
    double v = f * yd + cy();
    if (slip_dx != 0.0 || slip_dy != 0.0 || slip_deg != 0.0) {
        const double a = slip_deg * kDegToRad;
        const double du = u - cx();
        const double dv = v - cy();
        u = cx() + std::cos(a) * du - std::sin(a) * dv + slip_dx;
        v = cy() + std::sin(a) * du + std::cos(a) * dv + slip_dy;
    }
    return {static_cast<float>(u), static_cast<float>(v)};
}

Eigen::Vector3f RigCamera::ray(Vec2 pixel) const {
    double u = pixel.x;
    double v = pixel.y;
    if (slip_dx != 0.0 || slip_dy != 0.0 || slip_deg != 0.0) {
        const double a = -slip_deg * kDegToRad;
        const double du = u - slip_dx - cx();
        const double dv = v - slip_dy - cy();
        u = cx() + std::cos(a) * du - std::sin(a) * dv;
        v = cy() + std::sin(a) * du + std::cos(a) * dv;
    }
    const double f = fx();
    const double xd = (u - cx()) / f;
    const double yd = (v - cy()) / f;
    double x = xd;
    double y = yd;
    const auto [k1, k2, p1, p2, k3] = lens;
    if (k1 != 0.0 || k2 != 0.0 || p1 != 0.0 || p2 != 0.0 || k3 != 0.0) {
        for (int it = 0; it < 8; ++it) {
            const double r2 = x * x + y * y;
            const double radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
            const double dx = 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
            const double dy = p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
            x = (xd - dx) / radial;
            y = (yd - dy) / radial;
        }
    }
    return {static_cast<float>(x), static_cast<float>(y), 1.0F};
}

Eigen::Vector3f RigCamera::toWorldDirection(const Eigen::Vector3f& d) const {
    const Eigen::Vector3f z = (target - position()).normalized();
    const Eigen::Vector3f x(1.0F, 0.0F, 0.0F);
    const Eigen::Vector3f y = z.cross(x);
    return d.x() * x + d.y() * y + d.z() * z;
}

Eigen::Vector3f gazeDirection(float yaw, float pitch) {
    return {std::sin(yaw) * std::cos(pitch), std::sin(pitch), std::cos(yaw) * std::cos(pitch)};
}

RigRenderer::RigRenderer(const Rig& rig, std::vector<int> dot_vertices,
                         std::vector<MarkerColor> colors, const RigRenderOptions& options,
                         int width, int height)
    : rig_(rig),
      dots_(std::move(dot_vertices)),
      colors_(std::move(colors)),
      options_(options),
      width_(width),
      height_(height) {
    if (width < 2 || width % 2 != 0 || height < 2) {
        throw Error("rig synth: frame size must be at least 2x2 with an even width (YUYV)");
    }
    Rng rng(mix64(options.seed ^ 0x0157EULL));
    noise_.resize(kNoiseSize);
    for (std::int8_t& n : noise_) {
        n = static_cast<std::int8_t>(
            std::clamp(std::lround(rng.gaussian() * options.noise_sigma), -127L, 127L));
    }
    const auto pixels = static_cast<std::size_t>(width) * height;
    normals_.resize(static_cast<std::size_t>(rig.vertexCount()));
    screen_.resize(normals_.size());
    vshade_.resize(normals_.size());
    depth_.resize(pixels);
    shade_.resize(pixels);
    surface_.resize(pixels);
    eye_mask_.resize(pixels);
    eye_rgb_.resize(3 * pixels);
}

void RigRenderer::rasterise(const RigCamera& camera, std::span<const Eigen::Vector3f> verts) {
    rig_.normals(verts, normals_);
    const Eigen::Vector3f eye = camera.position();
    const Eigen::Vector3f light = eye + Eigen::Vector3f(0.0F, 0.06F, 0.0F);
    for (std::size_t v = 0; v < verts.size(); ++v) {
        const Eigen::Vector3f c = camera.toCamera(verts[v]);
        const Vec2 s = c.z() > 0.01F ? camera.project(c) : Vec2{kInf, kInf};
        screen_[v] = {s.x, s.y, c.z()};
        const float lambert = std::max(0.0F, normals_[v].dot((light - verts[v]).normalized()));
        vshade_[v] = kAmbient + (1.0F - kAmbient) * lambert;
    }
    std::fill(depth_.begin(), depth_.end(), kInf);
    std::fill(eye_mask_.begin(), eye_mask_.end(), std::uint8_t{0});
    for (const Eigen::Vector3i& t : rig_.triangles()) {
        const Eigen::Vector3f& a = screen_[t[0]];
        const Eigen::Vector3f& b = screen_[t[1]];
        const Eigen::Vector3f& c = screen_[t[2]];
        if (!std::isfinite(a.x()) || !std::isfinite(b.x()) || !std::isfinite(c.x())) continue;
        // Back faces (the rig's triangles wind counter-clockwise seen from outside) are hidden
        // behind front ones anyway: skipping them halves the work.
        const Eigen::Vector3f& pa = verts[t[0]];
        if ((verts[t[1]] - pa).cross(verts[t[2]] - pa).dot(eye - pa) <= 0.0F) continue;
        const float area = (b.x() - a.x()) * (c.y() - a.y()) - (b.y() - a.y()) * (c.x() - a.x());
        if (std::abs(area) < 1e-9F) continue;
        const int x0 = std::max(0, static_cast<int>(std::ceil(std::min({a.x(), b.x(), c.x()}))));
        const int x1 =
            std::min(width_ - 1, static_cast<int>(std::floor(std::max({a.x(), b.x(), c.x()}))));
        const int y0 = std::max(0, static_cast<int>(std::ceil(std::min({a.y(), b.y(), c.y()}))));
        const int y1 =
            std::min(height_ - 1, static_cast<int>(std::floor(std::max({a.y(), b.y(), c.y()}))));
        const float inv = 1.0F / area;
        for (int y = y0; y <= y1; ++y) {
            for (int x = x0; x <= x1; ++x) {
                const auto px = static_cast<float>(x);
                const auto py = static_cast<float>(y);
                // Barycentric weights of b and c; a's is the rest. Inside: all >= 0.
                const float wb =
                    ((px - a.x()) * (c.y() - a.y()) - (py - a.y()) * (c.x() - a.x())) * inv;
                const float wc =
                    ((b.x() - a.x()) * (py - a.y()) - (b.y() - a.y()) * (px - a.x())) * inv;
                const float wa = 1.0F - wb - wc;
                if (wa < 0.0F || wb < 0.0F || wc < 0.0F) continue;
                const float z = wa * a.z() + wb * b.z() + wc * c.z();
                const std::size_t i = static_cast<std::size_t>(y) * width_ + x;
                if (z >= depth_[i]) continue;
                depth_[i] = z;
                shade_[i] = wa * vshade_[t[0]] + wb * vshade_[t[1]] + wc * vshade_[t[2]];
                surface_[i] = wa * verts[t[0]] + wb * verts[t[1]] + wc * verts[t[2]];
            }
        }
    }
}

namespace {

constexpr float kSclera[3] = {235.0F, 228.0F, 220.0F};
constexpr float kIrisColor[2][3] = {{92.0F, 62.0F, 42.0F}, {78.0F, 96.0F, 112.0F}};
constexpr float kPupilColor[3] = {14.0F, 11.0F, 11.0F};
constexpr float kSocket[3] = {196.0F, 120.0F, 112.0F};
constexpr float kSpecularColor = 255.0F;
constexpr float kLash[3] = {40.0F, 25.0F, 22.0F};
constexpr float kLashWidth = 0.0010F;   // metres at the middle of the upper lid
constexpr float kLowerWidth = 0.0004F;  // the lower lid's line
constexpr float kLowerDark = 0.3F;

float edge01(float v) {
    return std::clamp(v + 0.5F, 0.0F, 1.0F);
}

}  // namespace

// Per pixel of each eye's box: the camera ray against the ball; where the ball is nearer than
// the skin (or no skin is there) the pixel shows it; where no skin and no ball, the socket.
void RigRenderer::castEyes(const RigCamera& camera) {
    if (eyes_.empty()) return;
    const Eigen::Vector3f o = camera.position();
    const Eigen::Vector3f light = o + Eigen::Vector3f(0.0F, 0.06F, 0.0F);
    const Eigen::Vector3f forward = (camera.target - o).normalized();
    const Eigen::Vector3f ax = camera.toWorldDirection({1.0F, 0.0F, 0.0F});
    const Eigen::Vector3f ay = camera.toWorldDirection({0.0F, 1.0F, 0.0F});
    const auto f = static_cast<float>(camera.fx());
    for (const RigEyeball& e : eyes_) {
        const Eigen::Vector3f cc = camera.toCamera(e.centre);
        if (cc.z() <= 0.02F) continue;
        const Vec2 c = camera.project(cc);
        // The opening is wider than the ball: 1.7 radii around its centre, plus lens margin.
        const float r_px = f * e.radius / cc.z() * 1.7F + 6.0F;
        const int x0 = std::max(0, static_cast<int>(std::floor(c.x - r_px)));
        const int x1 = std::min(width_ - 1, static_cast<int>(std::ceil(c.x + r_px)));
        const int y0 = std::max(0, static_cast<int>(std::floor(c.y - r_px)));
        const int y1 = std::min(height_ - 1, static_cast<int>(std::ceil(c.y + r_px)));
        const float r2 = e.radius * e.radius;
        const float* iris = kIrisColor[std::clamp(e.iris, 0, 1)];
        for (int y = y0; y <= y1; ++y) {
            for (int x = x0; x <= x1; ++x) {
                const std::size_t i = static_cast<std::size_t>(y) * width_ + x;
                const Eigen::Vector3f cr =
                    camera.ray({static_cast<float>(x), static_cast<float>(y)});
                const Eigen::Vector3f d = (cr.x() * ax + cr.y() * ay + forward).normalized();
                const Eigen::Vector3f oc = o - e.centre;
                const float b = d.dot(oc);
                const float disc = b * b - (oc.squaredNorm() - r2);
                float* out = &eye_rgb_[3 * i];
                if (disc < 0.0F) {
                    if (depth_[i] == kInf && eye_mask_[i] == 0) {  // through the opening: socket
                        eye_mask_[i] = 1;
                        for (int k = 0; k < 3; ++k) out[k] = kSocket[k] * 0.62F;
                    }
                    continue;
                }
                const float t = -b - std::sqrt(disc);
                const float z = t * d.dot(forward);  // camera depth of the hit
                if (!(z < depth_[i])) continue;       // the skin (a lid) is in front
                const Eigen::Vector3f p = o + t * d;
                const Eigen::Vector3f n = (p - e.centre) / e.radius;
                const Eigen::Vector3f l = (light - p).normalized();
                const Eigen::Vector3f v = -d;
                const float lambert = std::max(0.0F, n.dot(l));
                const float shade = 0.40F + 0.60F * lambert;
                // One pixel's angular size on the ball, at this point.
                const float w = t / f / (e.radius * std::max(0.25F, n.dot(v)));
                const float ang = std::acos(std::clamp(n.dot(e.gaze), -1.0F, 1.0F));
                float col[3];
                for (int k = 0; k < 3; ++k) col[k] = kSclera[k];
                const float ia = edge01((kIrisAngle - ang) / w);
                if (ia > 0.0F) {
                    // The limbal ring: darker over the iris's outer fifth; fibres: a little
                    // radial variation.
                    const float ring = std::clamp((ang - 0.78F * kIrisAngle) / (0.22F * kIrisAngle),
                                                  0.0F, 1.0F);
                    const float dark = 1.0F - 0.45F * ring;
                    const float pa = edge01((kPupilAngle - ang) / w);
                    for (int k = 0; k < 3; ++k) {
                        const float ir = iris[k] * dark;
                        const float inner = ir + (kPupilColor[k] - ir) * pa;
                        col[k] += (inner - col[k]) * ia;
                    }
                }
                const Eigen::Vector3f h = (l + v).normalized();
                const float spec = std::pow(std::max(0.0F, n.dot(h)), 900.0F);
                for (int k = 0; k < 3; ++k) {
                    out[k] = col[k] * shade + (kSpecularColor - col[k] * shade) * 0.95F * spec;
                }
                eye_mask_[i] = 2;
            }
        }
        // Lashes: skin pixels within a lash's width (projected) of a margin's projection, on
        // its outer side (above the upper lid's margin, below the lower's), anti-aliased over a
        // pixel.
        // This eye's edges (their projection inside its box), and the box they span.
        lash_near_.clear();
        int lx0 = x1 + 1, lx1 = x0 - 1, ly0 = y1 + 1, ly1 = y0 - 1;
        for (const LashEdge& le : lashes_) {
            const Eigen::Vector3f& a = screen_[static_cast<std::size_t>(le.a)];
            const Eigen::Vector3f& b = screen_[static_cast<std::size_t>(le.b)];
            if (!std::isfinite(a.x()) || !std::isfinite(b.x())) continue;
            const float m = kLashWidth * f / std::min(a.z(), b.z()) + 2.0F;
            const int ex0 = static_cast<int>(std::floor(std::min(a.x(), b.x()) - m));
            const int ex1 = static_cast<int>(std::ceil(std::max(a.x(), b.x()) + m));
            const int ey0 = static_cast<int>(std::floor(std::min(a.y(), b.y()) - m));
            const int ey1 = static_cast<int>(std::ceil(std::max(a.y(), b.y()) + m));
            if (ex1 < x0 || ex0 > x1 || ey1 < y0 || ey0 > y1) continue;
            lash_near_.push_back({&le, ex0, ex1, ey0, ey1});
            lx0 = std::min(lx0, ex0);
            lx1 = std::max(lx1, ex1);
            ly0 = std::min(ly0, ey0);
            ly1 = std::max(ly1, ey1);
        }
        for (int y = std::max(y0, ly0); y <= std::min(y1, ly1); ++y) {
            for (int x = std::max(x0, lx0); x <= std::min(x1, lx1); ++x) {
                const std::size_t i = static_cast<std::size_t>(y) * width_ + x;
                if (eye_mask_[i] != 0 || depth_[i] == kInf) continue;
                const auto px = static_cast<float>(x);
                const auto py = static_cast<float>(y);
                float cover = 0.0F;
                for (const LashBox& lb : lash_near_) {
                    if (x < lb.x0 || x > lb.x1 || y < lb.y0 || y > lb.y1) continue;
                    const LashEdge& le = *lb.edge;
                    const Eigen::Vector3f& a = screen_[static_cast<std::size_t>(le.a)];
                    const Eigen::Vector3f& b = screen_[static_cast<std::size_t>(le.b)];
                    const float abx = b.x() - a.x();
                    const float aby = b.y() - a.y();
                    const float u = std::clamp(((px - a.x()) * abx + (py - a.y()) * aby) /
                                                   std::max(1e-6F, abx * abx + aby * aby),
                                               0.0F, 1.0F);
                    const float nx = a.x() + u * abx;
                    const float ny = a.y() + u * aby;
                    const float side = py - ny;  // image y is down
                    if (le.upper ? side > 0.5F : side < -0.5F) continue;
                    const float wgt = le.wa + (le.wb - le.wa) * u;
                    const float z = a.z() + u * (b.z() - a.z());
                    const float width =
                        (le.upper ? kLashWidth : kLowerWidth) * (0.35F + 0.65F * wgt) * f / z;
                    const float d = std::hypot(px - nx, py - ny);
                    const float c = edge01(width - d) * (le.upper ? 0.95F : kLowerDark);
                    cover = std::max(cover, c);
                }
                if (cover <= 0.0F) continue;
                float* out = &eye_rgb_[3 * i];
                for (int k = 0; k < 3; ++k) {
                    const float skin = kSkin[k] * shade_[i];
                    out[k] = skin + (kLash[k] * shade_[i] - skin) * cover;
                }
                eye_mask_[i] = 1;
            }
        }
    }
}

bool RigRenderer::ballRun(int x, int y, int reach, float& upper, float& lower) const {
    if (x < 0 || x >= width_) return false;
    const auto ball = [&](int r) {
        return r >= 0 && r < height_ && eye_mask_[static_cast<std::size_t>(r) * width_ + x] == 2;
    };
    int at = -1;
    for (int d = 0; d <= reach && at < 0; ++d) {
        if (ball(y - d)) at = y - d;
        else if (ball(y + d)) at = y + d;
    }
    if (at < 0) return false;
    int top = at;
    int bottom = at;
    while (ball(top - 1)) --top;
    while (ball(bottom + 1)) ++bottom;
    upper = static_cast<float>(top) - 0.5F;
    lower = static_cast<float>(bottom) + 0.5F;
    return true;
}

void RigRenderer::compose(float share, std::span<float> rgb) const {
    for (int y = 0; y < height_; ++y) {
        for (int x = 0; x < width_; ++x) {
            const std::size_t i = static_cast<std::size_t>(y) * width_ + x;
            float* o = &rgb[3 * i];
            if (eye_mask_[i] != 0) {
                for (int k = 0; k < 3; ++k) o[k] += share * eye_rgb_[3 * i + k];
            } else if (depth_[i] == kInf) {
                const float fall =
                    1.0F - 0.3F * static_cast<float>(y) / static_cast<float>(height_);
                for (int k = 0; k < 3; ++k) o[k] += share * kBackground[k] * fall;
            } else {
                for (int k = 0; k < 3; ++k) o[k] += share * kSkin[k] * shade_[i];
            }
        }
    }
}

// The surface point seen at (x, y) (pixel units, between centres): bilinear between the four
// surrounding pixel centres when they lie on one surface, else the nearest one's.
bool RigRenderer::surfaceAt(float x, float y, Eigen::Vector3f& out) const {
    const int x0 = static_cast<int>(std::floor(x));
    const int y0 = static_cast<int>(std::floor(y));
    if (x0 < 0 || y0 < 0 || x0 + 1 >= width_ || y0 + 1 >= height_) return false;
    const std::size_t i00 = static_cast<std::size_t>(y0) * width_ + x0;
    const std::size_t idx[4] = {i00, i00 + 1, i00 + width_, i00 + width_ + 1};
    float dmin = kInf;
    float dmax = -kInf;
    for (const std::size_t i : idx) {
        dmin = std::min(dmin, depth_[i]);
        dmax = std::max(dmax, depth_[i]);
    }
    const float fx = x - static_cast<float>(x0);
    const float fy = y - static_cast<float>(y0);
    if (dmax != kInf && dmax - dmin < kDepthStep) {
        out = (1.0F - fy) * ((1.0F - fx) * surface_[idx[0]] + fx * surface_[idx[1]]) +
              fy * ((1.0F - fx) * surface_[idx[2]] + fx * surface_[idx[3]]);
        return true;
    }
    const std::size_t near = idx[(fx >= 0.5F ? 1 : 0) + (fy >= 0.5F ? 2 : 0)];
    if (depth_[near] == kInf) return false;
    out = surface_[near];
    return true;
}

void RigRenderer::paintDot(const RigCamera& camera, std::size_t dot, const Eigen::Vector3f& p,
                           const Eigen::Vector3f& n, float share, std::span<float> rgb,
                           std::span<std::uint8_t> visible) const {
    const Eigen::Vector3f cam = camera.toCamera(p);
    if (cam.z() <= 0.01F || n.dot(camera.position() - p) <= 0.0F) return;  // facing away
    const Vec2 c = camera.project(cam);
    const auto radius = static_cast<float>(options_.dot_diameter_m / 2.0);
    const float r2 = radius * radius;
    const float r_px = static_cast<float>(camera.fx()) * radius / cam.z() * 1.6F + 3.0F;
    const int x0 = std::max(0, static_cast<int>(std::floor(c.x - r_px)));
    const int x1 = std::min(width_ - 1, static_cast<int>(std::ceil(c.x + r_px)));
    const int y0 = std::max(0, static_cast<int>(std::floor(c.y - r_px)));
    const int y1 = std::min(height_ - 1, static_cast<int>(std::ceil(c.y + r_px)));
    const Rgb paint = colors_[dot] == MarkerColor::Blue ? kBluePaint : kGreenPaint;
    const float pc[3] = {paint.r, paint.g, paint.b};
    bool seen = false;
    for (int y = y0; y <= y1; ++y) {
        for (int x = x0; x <= x1; ++x) {
            const std::size_t i = static_cast<std::size_t>(y) * width_ + x;
            if (depth_[i] == kInf || eye_mask_[i] != 0) continue;
            // Pixels well inside or well outside the disc need no sub-samples.
            const float d = (surface_[i] - p).norm();
            const float margin =
                1.5F * depth_[i] / static_cast<float>(camera.fx());  // 1.5 px in metres
            if (d > radius + margin) continue;
            int inside = d < radius - margin ? kSub * kSub : 0;
            const bool edge = inside == 0;
            for (int sy = 0; edge && sy < kSub; ++sy) {
                for (int sx = 0; sx < kSub; ++sx) {
                    Eigen::Vector3f s;
                    const float ox = (static_cast<float>(sx) + 0.5F) / kSub - 0.5F;
                    const float oy = (static_cast<float>(sy) + 0.5F) / kSub - 0.5F;
                    if (surfaceAt(static_cast<float>(x) + ox, static_cast<float>(y) + oy, s) &&
                        (s - p).squaredNorm() < r2) {
                        ++inside;
                    }
                }
            }
            if (inside == 0) continue;
            seen = true;
            const float cover = share * static_cast<float>(inside) / (kSub * kSub);
            float* o = &rgb[3 * i];
            // Replace this render's skin by paint, lit the same way.
            for (int k = 0; k < 3; ++k) o[k] += cover * (pc[k] - kSkin[k]) * shade_[i];
        }
    }
    if (!visible.empty() && seen) visible[dot] = centreSeen(camera, p) ? 1 : 0;
}

// The surface seen at the dot's centre pixel is the dot's own (not a lip in front of it).
bool RigRenderer::centreSeen(const RigCamera& camera, const Eigen::Vector3f& p) const {
    const Vec2 c = camera.projectWorld(p);
    const int ix = static_cast<int>(std::lround(c.x));
    const int iy = static_cast<int>(std::lround(c.y));
    if (ix < 0 || iy < 0 || ix >= width_ || iy >= height_) return false;
    const std::size_t i = static_cast<std::size_t>(iy) * width_ + ix;
    return depth_[i] != kInf && eye_mask_[i] == 0 &&
           (surface_[i] - p).norm() < static_cast<float>(options_.dot_diameter_m / 2.0);
}

void RigRenderer::visibility(const RigCamera& camera, std::span<const Eigen::Vector3f> vertices,
                             std::span<std::uint8_t> visible) {
    rasterise(camera, vertices);
    for (std::size_t d = 0; d < dots_.size(); ++d) {
        const auto v = static_cast<std::size_t>(dots_[d]);
        const bool facing = normals_[v].dot(camera.position() - vertices[v]) > 0.0F;
        visible[d] = facing && centreSeen(camera, vertices[v]) ? 1 : 0;
    }
}

void RigRenderer::accumulate(const RigCamera& camera, std::span<const Eigen::Vector3f> vertices,
                             float share, std::span<float> rgb, std::span<std::uint8_t> visible) {
    rasterise(camera, vertices);
    castEyes(camera);
    compose(share, rgb);
    if (!visible.empty()) std::fill(visible.begin(), visible.end(), std::uint8_t{0});
    for (std::size_t d = 0; d < dots_.size(); ++d) {
        const auto v = static_cast<std::size_t>(dots_[d]);
        paintDot(camera, d, vertices[v], normals_[v], share, rgb, visible);
    }
}

void RigRenderer::toYuyv(std::span<const float> rgb, float gain, float wb, std::uint64_t noise_key,
                         std::span<std::uint8_t> dst) const {
    const float gr = gain * (1.0F + wb);
    const float gg = gain;
    const float gb = gain * (1.0F - wb);
    if (dst.size() < static_cast<std::size_t>(width_) * height_ * 2 ||
        rgb.size() < static_cast<std::size_t>(width_) * height_ * 3) {
        throw Error("rig synth: frame buffer too small");
    }
    const std::size_t noise = mix64(noise_key ^ mix64(options_.seed)) % kNoiseSize;
    auto px = [&](int x, int y, float out[3]) {
        x = std::clamp(x, 0, width_ - 1);
        const float* p = &rgb[3 * (static_cast<std::size_t>(y) * width_ + x)];
        out[0] = toByte01(p[0] * gr);
        out[1] = toByte01(p[1] * gg);
        out[2] = toByte01(p[2] * gb);
    };
    auto put = [&](std::size_t at, float v) {
        const int n = noise_[(noise + at) & (kNoiseSize - 1)];
        dst[at] =
            static_cast<std::uint8_t>(std::clamp(static_cast<int>(v + 0.5F) + n, 0, 255));  // v > 0
    };
    for (int y = 0; y < height_; ++y) {
        for (int x = 0; x < width_; x += 2) {
            float l[3], c[3], r[3];
            px(x - 1, y, l);
            px(x, y, c);
            px(x + 1, y, r);
            const Rgb a{c[0], c[1], c[2]};
            const Rgb b{r[0], r[1], r[2]};
            const Rgb f{(l[0] + 2 * c[0] + r[0]) / 4, (l[1] + 2 * c[1] + r[1]) / 4,
                        (l[2] + 2 * c[2] + r[2]) / 4};
            const std::size_t at = (static_cast<std::size_t>(y) * width_ + x) * 2;
            put(at + 0, 16.0F + (65.481F * a.r + 128.553F * a.g + 24.966F * a.b) / 255.0F);
            put(at + 1, 128.0F + (-37.797F * f.r - 74.203F * f.g + 112.0F * f.b) / 255.0F);
            put(at + 2, 16.0F + (65.481F * b.r + 128.553F * b.g + 24.966F * b.b) / 255.0F);
            put(at + 3, 128.0F + (112.0F * f.r - 93.786F * f.g - 18.214F * f.b) / 255.0F);
        }
    }
}

}  // namespace facebox::synth
