// Calibration basis, quality report, fingerprint and pose averaging (see calibration.hpp).
#include "pipeline/calibration.hpp"

#include "pipeline/slip.hpp"

#include <Eigen/SVD>
#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>

#include "pipeline/error.hpp"
#include "pipeline/slip.hpp"

namespace facebox {
namespace {

// A blendshape whose largest marker offset is below this barely moved: tracker noise is of
// this order, so its column is noise and cannot be solved for.
constexpr double kMinMotionPx = 0.5;
// Above this condition number tracking noise is amplified enough to make weights jump.
constexpr double kMaxCondition = 1e3;

std::string formatNumber(double v, std::chars_format fmt, int precision) {
    char buf[64];
    const auto res = std::to_chars(buf, buf + sizeof buf, v, fmt, precision);
    return {buf, res.ptr};
}

std::string quoted(const std::string& s) {
    return "\"" + s + "\"";
}

// Length-prefixed, so no name can forge the separators of another.
void appendField(std::string& out, const std::string& s) {
    out += std::to_string(s.size());
    out += ':';
    out += s;
    out += ' ';
}

const std::string& regionName(const Layout& layout, int region) {
    static const std::string kUnknown = "?";
    return region >= 0 && static_cast<std::size_t>(region) < layout.regions.size()
               ? layout.regions[region]
               : kUnknown;
}

std::string canonicalText(const Layout& layout) {
    std::string text = "facebox-layout-1\n";
    for (const auto& m : layout.markers) {
        text += "marker ";
        appendField(text, m.name);
        appendField(text, regionName(layout, m.region));
        text += '\n';
    }
    for (const auto& g : layout.groups) {
        text += "group ";
        appendField(text, g.name);
        appendField(text, regionName(layout, g.region));
        text += '\n';
    }
    for (const auto& b : layout.blendshapes) {
        text += "blendshape ";
        appendField(text, b.name);
        appendField(text, b.group >= 0 && static_cast<std::size_t>(b.group) < layout.groups.size()
                              ? layout.groups[b.group].name
                              : std::string("?"));
        for (float v : b.influence) {
            // Fixed precision survives a float round trip through the config; +0 for -0.
            text += formatNumber(v == 0.0F ? 0.0 : v, std::chars_format::fixed, 6);
            text += ' ';
        }
        text += '\n';
    }
    return text;
}

}  // namespace

std::string layoutFingerprint(const Layout& layout) {
    std::uint64_t h = 14695981039346656037ULL;  // FNV-1a 64
    for (unsigned char c : canonicalText(layout)) {
        h ^= c;
        h *= 1099511628211ULL;
    }
    static const char kHex[] = "0123456789abcdef";
    std::string out(16, '0');
    for (int i = 15; i >= 0; --i, h >>= 4) out[i] = kHex[h & 0xF];
    return out;
}

Eigen::MatrixXd regionBasis(const Layout& layout, const Profile& profile, int region) {
    const std::vector<int> markers = layout.regionMarkers(region);
    const std::vector<int> shapes = layout.regionBlendshapes(region);
    const std::size_t count = layout.markers.size();
    if (profile.rest.size() != count || profile.poses.size() != layout.groups.size()) {
        throw Error("profile does not match the layout: " + std::to_string(profile.rest.size()) +
                    " rest positions and " + std::to_string(profile.poses.size()) + " poses for " +
                    std::to_string(count) + " markers and " + std::to_string(layout.groups.size()) +
                    " groups");
    }
    Eigen::MatrixXd basis(2 * static_cast<Eigen::Index>(markers.size()),
                          static_cast<Eigen::Index>(shapes.size()));
    for (std::size_t k = 0; k < shapes.size(); ++k) {
        const BlendshapeDef& shape = layout.blendshapes[shapes[k]];
        const std::vector<Vec2>& pose = profile.poses[shape.group];
        if (pose.size() != count || shape.influence.size() != count) {
            throw Error("blendshape " + quoted(shape.name) + ": pose or influence size does " +
                        "not match the " + std::to_string(count) + " markers of the layout");
        }
        for (std::size_t i = 0; i < markers.size(); ++i) {
            const int m = markers[i];
            const double f = shape.influence[m];
            const auto row = static_cast<Eigen::Index>(2 * i);
            const auto col = static_cast<Eigen::Index>(k);
            basis(row, col) = f * (static_cast<double>(pose[m].x) - profile.rest[m].x);
            basis(row + 1, col) = f * (static_cast<double>(pose[m].y) - profile.rest[m].y);
        }
    }
    return basis;
}

namespace {

struct RegionView {
    const Layout& layout;
    const std::string& name;
    const std::vector<int>& shapes;  // layout blendshape index of each column
    const Eigen::MatrixXd& basis;
};

double largestOffset(const Eigen::MatrixXd& basis, Eigen::Index col) {
    double best = 0.0;
    for (Eigen::Index r = 0; r + 1 < basis.rows(); r += 2) {
        best = std::max(best, std::hypot(basis(r, col), basis(r + 1, col)));
    }
    return best;
}

// Condition number and smallest singular value. A region without blendshapes has nothing to
// solve and keeps the defaults (0, 0).
void conditionOf(const Eigen::MatrixXd& basis, RegionQuality& q) {
    const Eigen::Index n = basis.cols();
    if (n == 0) return;
    double sigma_max = 0.0;
    double sigma_min = 0.0;
    if (basis.rows() > 0) {
        const Eigen::JacobiSVD<Eigen::MatrixXd> svd(basis);
        const Eigen::VectorXd& s = svd.singularValues();
        sigma_max = s(0);
        // Fewer rows than columns: at least n - rows singular values are exactly zero.
        sigma_min = basis.rows() >= n ? s(n - 1) : 0.0;
    }
    q.sigma_min = sigma_min;
    const bool singular = sigma_max <= 0.0 || sigma_min <= 1e-12 * sigma_max;
    q.condition = singular ? std::numeric_limits<double>::infinity() : sigma_max / sigma_min;
}

void zeroMotionWarnings(const RegionView& v, std::vector<char>& still, QualityReport& report) {
    for (Eigen::Index k = 0; k < v.basis.cols(); ++k) {
        const double offset = largestOffset(v.basis, k);
        still[k] = offset < kMinMotionPx;
        if (!still[k]) continue;
        const BlendshapeDef& shape = v.layout.blendshapes[v.shapes[k]];
        report.warnings.push_back(
            "region " + quoted(v.name) + ": blendshape " + quoted(shape.name) +
            " barely moves its markers (largest offset " +
            formatNumber(offset, std::chars_format::fixed, 2) + " px): re-pose group " +
            quoted(v.layout.groups[shape.group].name) + " or check its influences");
    }
}

// Lists the pairs above the cosine threshold and warns about the parallel ones. Marks the
// second column of each opposing pair in `partner`.
void pairReport(const RegionView& v, const std::vector<char>& still, std::vector<char>& partner,
                QualityReport& report) {
    const Eigen::Index n = v.basis.cols();
    for (Eigen::Index a = 0; a < n; ++a) {
        for (Eigen::Index b = a + 1; b < n; ++b) {
            // A still column's direction is tracker noise; it has its own warning.
            if (still[a] || still[b]) continue;
            const double cosine = v.basis.col(a).dot(v.basis.col(b)) /
                                  (v.basis.col(a).norm() * v.basis.col(b).norm());
            if (std::abs(cosine) <= kPairCosineThreshold) continue;
            const BlendshapeDef& sa = v.layout.blendshapes[v.shapes[a]];
            const BlendshapeDef& sb = v.layout.blendshapes[v.shapes[b]];
            report.pairs.push_back({v.name, sa.name, sb.name, cosine});
            if (cosine < 0.0) {  // opposing pairs are expected (jawLeft/jawRight)
                partner[b] = 1;
                continue;
            }
            std::string text = "region " + quoted(v.name) + ": blendshapes " + quoted(sa.name) +
                               " and " + quoted(sb.name) + " are nearly parallel (cos " +
                               formatNumber(cosine, std::chars_format::fixed, 2) +
                               "): the solver cannot tell them apart; ";
            text += sa.group == sb.group
                        ? "both come from group " + quoted(v.layout.groups[sa.group].name) +
                              ": give them influences on different markers"
                        : "re-pose one of them more distinctly";
            report.warnings.push_back(std::move(text));
        }
    }
}

// Opposing pairs make B ill-conditioned by design (their sum is nearly zero) and the solver's
// ridge resolves that, and still columns have their own warning, so this judges the basis
// without the second of each opposing pair and without still columns.
void conditionWarning(const RegionView& v, const std::vector<char>& still,
                      const std::vector<char>& partner, QualityReport& report) {
    std::vector<Eigen::Index> keep;
    for (Eigen::Index k = 0; k < v.basis.cols(); ++k) {
        if (!partner[k] && !still[k]) keep.push_back(k);
    }
    const Eigen::MatrixXd reduced = v.basis(Eigen::all, keep);
    RegionQuality q;
    conditionOf(reduced, q);
    if (std::isinf(q.condition)) {
        report.warnings.push_back("region " + quoted(v.name) +
                                  ": the basis is singular: some blendshape is a combination of "
                                  "others, so their weights are arbitrary; re-pose its groups "
                                  "more distinctly");
    } else if (q.condition > kMaxCondition) {
        report.warnings.push_back(
            "region " + quoted(v.name) + ": the basis is ill-conditioned (condition " +
            formatNumber(q.condition, std::chars_format::scientific, 1) +
            "): tracking noise will make the weights jump; re-pose its groups more distinctly");
    }
}

}  // namespace

namespace {

// A rigid marker that a pose moves is read as helmet slip in every frame of that expression
// (and, with two rigid markers, spreads its motion over the slip's shift and rotation). On
// the rig synth, forehead_c and nose_bridge move 2-2.5 px under the brow shapes and cost the
// still clip 0.031 -> 0.036 weight RMSE; more than kRigidMotion px in a pose is worth a
// warning. The poses are already without the slip (PoseAccumulator::addWithoutSlip).
constexpr double kRigidMotion = 1.5;

void rigidWarnings(const Layout& layout, const Profile& profile, QualityReport& report) {
    for (std::size_t m = 0; m < layout.markers.size() && m < profile.rest.size(); ++m) {
        if (!layout.markers[m].rigid) continue;
        double worst = 0.0;
        std::size_t worst_group = 0;
        for (std::size_t g = 0; g < profile.poses.size(); ++g) {
            if (m >= profile.poses[g].size()) continue;
            const double d = std::hypot(profile.poses[g][m].x - profile.rest[m].x,
                                        profile.poses[g][m].y - profile.rest[m].y);
            if (d > worst) {
                worst = d;
                worst_group = g;
            }
        }
        if (worst <= kRigidMotion) continue;
        char moved[32];
        std::snprintf(moved, sizeof moved, "%.1f", worst);
        report.warnings.push_back("rigid marker " + quoted(layout.markers[m].name) + " moves " +
                                  moved + " px in pose " + quoted(layout.groups[worst_group].name) +
                                  ": it is read as helmet slip; paint rigid dots where no "
                                  "expression moves the skin, or mark this one not rigid");
    }
}

}  // namespace

QualityReport assessQuality(const Layout& layout, const Profile& profile) {
    QualityReport report;
    for (std::size_t r = 0; r < layout.regions.size(); ++r) {
        const int region = static_cast<int>(r);
        const std::vector<int> shapes = layout.regionBlendshapes(region);
        const Eigen::MatrixXd basis = regionBasis(layout, profile, region);
        const RegionView view{layout, layout.regions[r], shapes, basis};
        RegionQuality q;
        q.region = layout.regions[r];
        q.markers = static_cast<int>(basis.rows() / 2);
        q.blendshapes = static_cast<int>(basis.cols());
        conditionOf(basis, q);
        std::vector<char> still(shapes.size(), 0);
        std::vector<char> partner(shapes.size(), 0);
        zeroMotionWarnings(view, still, report);
        pairReport(view, still, partner, report);
        conditionWarning(view, still, partner, report);
        report.regions.push_back(std::move(q));
    }
    rigidWarnings(layout, profile, report);
    return report;
}

namespace {

bool finite(Vec2 p) {
    return std::isfinite(p.x) && std::isfinite(p.y);
}

void checkProfileInput(const Layout& layout, const std::vector<Vec2>& rest,
                       std::vector<std::vector<Vec2>>& poses) {
    const std::size_t count = layout.markers.size();
    if (rest.size() != count) {
        throw Error("calibration: rest pose has " + std::to_string(rest.size()) +
                    " markers, the layout " + std::to_string(count));
    }
    if (poses.size() != layout.groups.size()) {
        throw Error("calibration: " + std::to_string(poses.size()) + " poses for " +
                    std::to_string(layout.groups.size()) + " groups");
    }
    for (std::size_t m = 0; m < count; ++m) {
        if (!finite(rest[m])) {
            throw Error("calibration: marker " + quoted(layout.markers[m].name) +
                        " was never tracked in the rest pose");
        }
    }
    for (const auto& shape : layout.blendshapes) {
        if (shape.influence.size() != count) {
            throw Error("calibration: blendshape " + quoted(shape.name) + " has " +
                        std::to_string(shape.influence.size()) + " influences for " +
                        std::to_string(count) + " markers");
        }
    }
    for (std::size_t g = 0; g < poses.size(); ++g) {
        const std::string& group = layout.groups[g].name;
        if (poses[g].size() != count) {
            throw Error("calibration: pose of group " + quoted(group) + " has " +
                        std::to_string(poses[g].size()) + " markers, the layout " +
                        std::to_string(count));
        }
        for (std::size_t m = 0; m < count; ++m) {
            if (finite(poses[g][m])) continue;
            if (layout.markers[m].region == layout.groups[g].region) {
                throw Error("calibration: marker " + quoted(layout.markers[m].name) +
                            " was never tracked in the pose of group " + quoted(group));
            }
            // Outside the group's region the marker is not part of its basis; keep the
            // profile finite (JSON has no NaN) with the rest position.
            poses[g][m] = rest[m];
        }
    }
}

}  // namespace

Profile makeProfile(const Layout& layout, std::vector<Vec2> rest,
                    std::vector<std::vector<Vec2>> poses) {
    checkProfileInput(layout, rest, poses);
    Profile profile;
    profile.layout_fingerprint = layoutFingerprint(layout);
    for (const auto& m : layout.markers) profile.markers.push_back(m.name);
    for (const auto& g : layout.groups) profile.groups.push_back(g.name);
    profile.rest = std::move(rest);
    profile.poses = std::move(poses);
    profile.quality = assessQuality(layout, profile);
    return profile;
}

PoseAccumulator::PoseAccumulator(std::size_t markers)
    : sx_(markers, 0.0), sy_(markers, 0.0), counts_(markers, 0), stabilised_(markers),
      use_(markers, 0), scratch_(markers) {}

void PoseAccumulator::reset() {
    frames_ = 0;
    std::fill(sx_.begin(), sx_.end(), 0.0);
    std::fill(sy_.begin(), sy_.end(), 0.0);
    std::fill(counts_.begin(), counts_.end(), 0);
}

void PoseAccumulator::add(std::span<const MarkerObservation> frame) {
    ++frames_;
    const std::size_t n = std::min(frame.size(), counts_.size());
    for (std::size_t m = 0; m < n; ++m) {
        if (frame[m].lost) continue;
        sx_[m] += frame[m].pos.x;
        sy_[m] += frame[m].pos.y;
        ++counts_[m];
    }
}

void PoseAccumulator::addWithoutSlip(std::span<const MarkerObservation> frame,
                                     std::span<const Vec2> rest, std::span<const char> rigid) {
    const std::size_t n = std::min({frame.size(), stabilised_.size(), rest.size(), rigid.size()});
    std::vector<Vec2>& to = scratch_;
    for (std::size_t m = 0; m < n; ++m) {
        use_[m] = rigid[m] != 0 && !frame[m].lost && std::isfinite(rest[m].x) ? 1 : 0;
        to[m] = frame[m].pos;
    }
    const Similarity slip = estimateSimilarity(rest.first(n), std::span<const Vec2>(to).first(n),
                                               std::span<const char>(use_).first(n));
    for (std::size_t m = 0; m < n; ++m) {
        stabilised_[m] = frame[m];
        stabilised_[m].pos = slip.undo(frame[m].pos);
    }
    add(std::span<const MarkerObservation>(stabilised_).first(n));
}

std::vector<char> rigidMarkers(const Layout& layout) {
    std::vector<char> r(layout.markers.size(), 0);
    for (std::size_t m = 0; m < r.size(); ++m) r[m] = layout.markers[m].rigid ? 1 : 0;
    return r;
}

std::vector<Vec2> PoseAccumulator::mean() const {
    constexpr float kNan = std::numeric_limits<float>::quiet_NaN();
    std::vector<Vec2> out(counts_.size(), Vec2{kNan, kNan});
    for (std::size_t m = 0; m < counts_.size(); ++m) {
        if (counts_[m] == 0) continue;
        out[m] = {static_cast<float>(sx_[m] / counts_[m]), static_cast<float>(sy_[m] / counts_[m])};
    }
    return out;
}

}  // namespace facebox
