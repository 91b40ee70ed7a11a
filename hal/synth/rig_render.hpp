// Renders the Face Cap rig (rig.hpp) through a perspective helmet camera, as YUYV frames.
// Face Cap by Bannaflak (https://www.bannaflak.com/face-cap).
//
// RigCamera: a pinhole camera orbiting a point in front of the face at `distance_m`, pitched
// by `tilt_deg` (positive: the camera sits above the face and looks down at it), horizontal
// field of view `hfov_deg`; then OpenCV's pinhole distortion (k1, k2, p1, p2, k3) on the
// normalised coordinates, then helmet slip (a 2-D similarity about the frame centre). Pixel
// centres at integer coordinates (pipeline/types.hpp); cx = (width - 1) / 2.
//
// RigRenderer: the deformed mesh is rasterised into a z-buffer at one sample per pixel (the
// rig's triangles are a few pixels across, so vertices are projected through the full camera,
// distortion and slip included, and triangles are filled straight between them), keeping per
// pixel the depth, a Gouraud-interpolated Lambert shade (light at the camera, a little above)
// and the 3-D surface point. A dot is paint on the surface: the set of surface points within
// its radius (3-D) of the dot's vertex, so it is foreshortened by the surface (an ellipse),
// bends with it and is hidden where something is in front (the z-buffer keeps only the front
// surface: a lower lip dot behind the upper lip disappears). Its edge is anti-aliased with 4x4
// sub-samples per pixel, the surface point at each interpolated between pixel centres.
// Frames are accumulated in float RGB (several renders averaged make motion blur), then
// converted once to BT.601 YUYV (chroma co-sited with the even pixel, [1 2 1] / 4) with a
// gain, a white-balance shift and Gaussian sensor noise from a table.
//
// Eyes: the rig's mesh is skin only, its eye openings are holes. An eyeball (RigEyeball) is a
// sphere behind each opening, ray-cast per pixel (the pixel's ray through the inverse of the
// camera: slip undone, the lens undistorted) and shown where it is nearer than the skin in the
// z-buffer, so the lids cover it as they close. Sclera (bright under the helmet light, softly
// shaded), an iris as a cap of the sphere around the gaze (angular radius asin(6/12) = 30
// degrees, a darker limbal ring), a pupil (12 degrees), the light's specular highlight where
// the normal meets the half vector; the iris and pupil edges are anti-aliased analytically
// (coverage from the angle's distance to the edge over one pixel's angular size). Through the
// opening around the ball (the corners, wider than the ball): the socket, a dim pink. Lashes
// (setLashes()): a dark band on the skin just above the upper lid's margin (0.9 mm at the
// middle of the lid, thinner toward the corners) and a faint line under the lower one, so a
// closed eye shows the dark line where the lids meet, as a real one does.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "hal/synth/rig.hpp"
#include "pipeline/types.hpp"

namespace facebox::synth {

struct RigCamera {
    int width = 1280;
    int height = 720;
    double hfov_deg = 70.0;
    double distance_m = 0.27;
    double tilt_deg = 0.0;
    Eigen::Vector3f target{0.0F, -0.005F, 0.055F};  // the point the camera looks at, rig space
    std::array<double, 5> lens{};                   // k1, k2, p1, p2, k3 (OpenCV order)
    double slip_dx = 0.0;                           // helmet slip in pixels and degrees
    double slip_dy = 0.0;
    double slip_deg = 0.0;

    [[nodiscard]] double fx() const;  // = fy, pixels
    [[nodiscard]] double cx() const { return (width - 1) / 2.0; }
    [[nodiscard]] double cy() const { return (height - 1) / 2.0; }
    [[nodiscard]] Eigen::Vector3f position() const;
    // Rig space -> camera space (x right, y down, z forward, metres).
    [[nodiscard]] Eigen::Vector3f toCamera(const Eigen::Vector3f& p) const;
    // Camera space (z > 0) -> pixel: pinhole, distortion, slip.
    [[nodiscard]] Vec2 project(const Eigen::Vector3f& cam) const;
    [[nodiscard]] Vec2 projectWorld(const Eigen::Vector3f& p) const { return project(toCamera(p)); }
    // The inverse of project(): the camera-space ray (x, y, 1) through a pixel (slip undone,
    // the distortion inverted by fixed-point iteration, as OpenCV's undistortPoints).
    [[nodiscard]] Eigen::Vector3f ray(Vec2 pixel) const;
    // A camera-space direction in rig space.
    [[nodiscard]] Eigen::Vector3f toWorldDirection(const Eigen::Vector3f& d) const;
};

// An eyeball behind an eye opening, rig space (metres). gaze: unit, (sin yaw cos pitch,
// sin pitch, cos yaw cos pitch): yaw > 0 toward the subject's left (+x), pitch > 0 up.
struct RigEyeball {
    Eigen::Vector3f centre{0.0F, 0.0F, 0.0F};
    float radius = 0.012F;
    Eigen::Vector3f gaze{0.0F, 0.0F, 1.0F};
    // Irises of the two eyes: 0 brown, 1 blue-grey.
    int iris = 0;
};
inline constexpr float kIrisAngle = 0.5235988F;   // asin(6 / 12): the iris cap's half angle
inline constexpr float kPupilAngle = 0.2094395F;  // 12 degrees
// The gaze direction of a yaw and a pitch (radians), rig space.
Eigen::Vector3f gazeDirection(float yaw, float pitch);

struct RigRenderOptions {
    double dot_diameter_m = 0.0035;
    double noise_sigma = 3.0;  // 8-bit levels, every YUYV byte
    std::uint64_t seed = 1;
};

class RigRenderer {
  public:
    RigRenderer(const Rig& rig, std::vector<int> dot_vertices, std::vector<MarkerColor> colors,
                const RigRenderOptions& options, int width, int height);

    // Renders the mesh with deformed `vertices` and adds share * its RGB to `rgb` (3 floats per
    // pixel, 0..255). visible (optional, one per dot): the dot's centre is seen by the camera.
    void accumulate(const RigCamera& camera, std::span<const Eigen::Vector3f> vertices, float share,
                    std::span<float> rgb, std::span<std::uint8_t> visible = {});
    // The eyeballs drawn by the following accumulate() calls (none: no eyes).
    void setEyes(std::span<const RigEyeball> eyes) { eyes_.assign(eyes.begin(), eyes.end()); }
    // The lid margins (pairs of mesh vertices, the mesh's open boundary) and per vertex of
    // them a weight 0..1 (the lash's thickness there, 1 at the middle of the lid).
    struct LashEdge {
        int a = 0, b = 0;
        float wa = 1.0F, wb = 1.0F;
        bool upper = true;  // the upper lid's lashes; false: the lower lid's faint line
    };
    void setLashes(std::vector<LashEdge> edges) { lashes_ = std::move(edges); }
    // After accumulate(): the rows where the eyeball is seen in column x around row y (the
    // last render): upper = its first row - 0.5, lower = its last + 0.5, the run of ball pixels
    // through (or nearest to, within `reach` rows) row y. false: no ball there (closed).
    [[nodiscard]] bool ballRun(int x, int y, int reach, float& upper, float& lower) const;
    // Only which dots the camera sees (their centre pixel shows the dot's own surface).
    void visibility(const RigCamera& camera, std::span<const Eigen::Vector3f> vertices,
                    std::span<std::uint8_t> visible);
    // RGB -> YUYV, R and B multiplied by gain * (1 +- wb), G by gain, noise keyed by noise_key.
    void toYuyv(std::span<const float> rgb, float gain, float wb, std::uint64_t noise_key,
                std::span<std::uint8_t> dst) const;

    [[nodiscard]] int width() const { return width_; }
    [[nodiscard]] int height() const { return height_; }

  private:
    void rasterise(const RigCamera& camera, std::span<const Eigen::Vector3f> vertices);
    void compose(float share, std::span<float> rgb) const;
    void castEyes(const RigCamera& camera);
    void paintDot(const RigCamera& camera, std::size_t dot, const Eigen::Vector3f& p,
                  const Eigen::Vector3f& n, float share, std::span<float> rgb,
                  std::span<std::uint8_t> visible) const;
    [[nodiscard]] bool centreSeen(const RigCamera& camera, const Eigen::Vector3f& p) const;
    [[nodiscard]] bool surfaceAt(float x, float y, Eigen::Vector3f& out) const;

    const Rig& rig_;
    std::vector<int> dots_;
    std::vector<MarkerColor> colors_;
    RigRenderOptions options_;
    int width_;
    int height_;
    std::vector<std::int8_t> noise_;
    // Per-render scratch, reused (the synth is offline; sized once).
    std::vector<Eigen::Vector3f> normals_;
    std::vector<Eigen::Vector3f> screen_;  // x, y pixels, z camera depth
    std::vector<float> vshade_;
    std::vector<float> depth_;
    std::vector<float> shade_;
    std::vector<Eigen::Vector3f> surface_;
    std::vector<RigEyeball> eyes_;
    std::vector<LashEdge> lashes_;
    struct LashBox {
        const LashEdge* edge;
        int x0, x1, y0, y1;
    };
    std::vector<LashBox> lash_near_;  // per eye: its edges and the pixels they may darken
    std::vector<std::uint8_t> eye_mask_;  // 1: the pixel shows socket or lashes, 2: the ball
    std::vector<float> eye_rgb_;          // its colour there (3 per pixel)
};

}  // namespace facebox::synth
