// A real face rig for the rig synth (`facebox synth --rig DIR`): the Face Cap head.
//
// Model: Face Cap by Bannaflak (https://www.bannaflak.com/face-cap), decoded into plain arrays
// (the rig format is documented in the rig folder's README.md and rig.json): neutral vertex
// positions, one delta per ARKit morph target and vertex, and the triangles, all little endian.
// Metres; x = the subject's left, y = up, z = out of the face toward a frontal camera.
//
// The deformation is the rig's own: vertex = neutral + sum_k w_k * delta_k (3-D, linear); the
// 2-D image positions a camera sees are not linear in the weights (perspective, occlusion),
// which is the point of rendering it.
//
// Also here: the rig's recorded performance (performance.csv: time_s, then the 52 weights),
// resampled by linear interpolation, and the fixed set of painted dots (vertex per marker name
// of the default layout).
#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace facebox::synth {

class Rig {
  public:
    // Loads DIR/rig.json and DIR/rig.bin; checks the binary's size against the counts in the
    // JSON and every triangle index against the vertex count. Throws facebox::Error naming
    // the file and what is wrong.
    static Rig load(const std::string& dir);

    [[nodiscard]] int vertexCount() const { return static_cast<int>(neutral_.size()); }
    [[nodiscard]] int targetCount() const { return static_cast<int>(names_.size()); }
    [[nodiscard]] int triangleCount() const { return static_cast<int>(triangles_.size()); }
    [[nodiscard]] const std::vector<std::string>& targetNames() const { return names_; }
    [[nodiscard]] std::span<const Eigen::Vector3f> neutral() const { return neutral_; }
    [[nodiscard]] std::span<const Eigen::Vector3f> delta(int target) const;
    [[nodiscard]] std::span<const Eigen::Vector3i> triangles() const { return triangles_; }

    // Index of a target by the file's name (browDown_L) or its ARKit spelling (browDownLeft);
    // -1 if none.
    [[nodiscard]] int targetIndex(std::string_view name) const;

    // out[v] = neutral[v] + sum_k weights[k] * delta_k[v]; weights has targetCount() entries.
    void deform(std::span<const float> weights, std::span<Eigen::Vector3f> out) const;
    // Area-weighted vertex normals of a deformed mesh (unit length).
    void normals(std::span<const Eigen::Vector3f> vertices, std::span<Eigen::Vector3f> out) const;

  private:
    std::vector<std::string> names_;
    std::vector<Eigen::Vector3f> neutral_;
    std::vector<Eigen::Vector3f> deltas_;  // target-major
    std::vector<Eigen::Vector3i> triangles_;
};

// The file's target name in ARKit spelling: "browDown_L" -> "browDownLeft" (others unchanged).
std::string arkitName(std::string_view rig_name);

// A recorded performance: rows of weights in the rig's target order, at the file's times.
class RigPerformance {
  public:
    // Reads a CSV with a header "time_s,<target>,..." (names as the rig's, any order, every
    // column must name a rig target); missing targets are 0. Throws facebox::Error.
    static RigPerformance load(const std::string& path, const Rig& rig);

    [[nodiscard]] double duration() const { return times_.empty() ? 0.0 : times_.back(); }
    [[nodiscard]] int rows() const { return static_cast<int>(times_.size()); }
    // Weights at time t (seconds, clamped to the recording), linearly interpolated.
    void sample(double t, std::span<float> out) const;

  private:
    int targets_ = 0;
    std::vector<double> times_;
    std::vector<float> weights_;  // row-major
};

// A painted dot: the marker name (default layout names) and the rig vertex it sits on.
struct RigDot {
    const char* marker;
    int vertex;
    bool rigid;  // no blendshape of the layout moves it by more than ~1 mm (forehead, nose bridge)
};
// The fixed dot set, in the default layout's marker order (docs/SYNTH.md lists it).
std::span<const RigDot> rigDots();

}  // namespace facebox::synth
