// Calibration (thesis 3.6.2 and 4.5): from a rest pose and one captured pose per group to
// the blendshape basis, and a report on how well that basis can be solved.
//
// Blendshape j of group g has the vector (pose_g - rest) multiplied marker by marker by its
// `influence`, restricted to the markers of g's region; the vectors of a region are the
// columns of its basis B (2 rows per marker: x then y). The quality report gives each
// region's condition number (from the SVD of B) and every pair of columns whose |cosine|
// exceeds 0.95: nearly parallel pairs are warnings (the thesis' pucker vs funnel), nearly
// opposite ones are "opposing" and fine.
#pragma once

#include <Eigen/Core>
#include <span>
#include <string>
#include <vector>

#include "pipeline/layout.hpp"
#include "pipeline/profile.hpp"
#include "pipeline/tracker.hpp"

namespace facebox {

inline constexpr double kPairCosineThreshold = 0.95;

// Stable fingerprint of what a profile depends on: marker, region, group and blendshape names
// and the influences (not positions or windows, which may be tuned after calibrating).
std::string layoutFingerprint(const Layout& layout);

// Region basis B: rows 2*i, 2*i+1 are x, y of layout.regionMarkers(region)[i]; column k is
// layout.regionBlendshapes(region)[k].
Eigen::MatrixXd regionBasis(const Layout& layout, const Profile& profile, int region);

QualityReport assessQuality(const Layout& layout, const Profile& profile);

// Builds a profile (names, fingerprint, quality report). Throws facebox::Error if sizes do
// not match the layout.
Profile makeProfile(const Layout& layout, std::vector<Vec2> rest,
                    std::vector<std::vector<Vec2>> poses);

// Mean marker positions over a run of frames; frames where a marker is lost do not count
// for that marker.
class PoseAccumulator {
public:
    explicit PoseAccumulator(std::size_t markers);
    void reset();
    void add(std::span<const MarkerObservation> frame);
    // add() once the helmet's slip against `rest` is removed: the similarity from the rest
    // positions of the markers with rigid[m] != 0 to where they are tracked in this frame
    // (pipeline/slip.hpp), undone on every marker; with no rigid marker tracked, as add().
    // Calibration captures poses this way, so a helmet that moved after the rest pose does
    // not read as part of the expression. No allocation.
    void addWithoutSlip(std::span<const MarkerObservation> frame, std::span<const Vec2> rest,
                        std::span<const char> rigid);
    [[nodiscard]] int frames() const { return frames_; }
    // Number of frames in which marker m was tracked.
    [[nodiscard]] int tracked(std::size_t m) const { return counts_[m]; }
    // Means; a marker never tracked gets NaN.
    [[nodiscard]] std::vector<Vec2> mean() const;

private:
    int frames_ = 0;
    std::vector<double> sx_, sy_;
    std::vector<int> counts_;
    std::vector<MarkerObservation> stabilised_;
    std::vector<char> use_;
    std::vector<Vec2> scratch_;
};

// rigid[m] = 1 for the layout's rigid markers (`rigid = true`), for addWithoutSlip.
std::vector<char> rigidMarkers(const Layout& layout);

}  // namespace facebox
