// Offline helpers: ranges, inputs, calibration from a recording.
#include "firmware-app/cli/offline.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "firmware-app/storage/profile_io.hpp"
#include "hal/lens.hpp"
#include "pipeline/calibration.hpp"
#include "pipeline/error.hpp"
#include "pipeline/eye_solver.hpp"
#include "pipeline/pipeline.hpp"

namespace facebox {
namespace {

bool parseNonNegative(std::string_view s, int& out) {
    if (s.empty()) return false;
    const auto r = std::from_chars(s.data(), s.data() + s.size(), out);
    return r.ec == std::errc() && r.ptr == s.data() + s.size() && out >= 0;
}

bool inRange(int i, const FrameRange& r) { return i >= r.first && i <= r.last; }

std::string rangeText(const FrameRange& r) {
    return std::to_string(r.first) + "-" + std::to_string(r.last);
}

}  // namespace

FrameRange parseFrameRange(const std::string& text, const std::string& what) {
    const auto dash = text.find('-');
    FrameRange r;
    if (dash == std::string::npos ||
        !parseNonNegative(std::string_view(text).substr(0, dash), r.first) ||
        !parseNonNegative(std::string_view(text).substr(dash + 1), r.last)) {
        throw Error(what + " " + text + ": expected a frame range FIRST-LAST, e.g. 10-40");
    }
    if (r.first > r.last) {
        throw Error(what + " " + text + ": first frame " + std::to_string(r.first) +
                    " is after last frame " + std::to_string(r.last));
    }
    return r;
}

std::pair<std::string, FrameRange> parsePoseArgument(const std::string& text) {
    const auto eq = text.find('=');
    if (eq == std::string::npos || eq == 0) {
        throw Error("--pose " + text + ": expected GROUP=FIRST-LAST, e.g. jaw_open=120-140");
    }
    const std::string group = text.substr(0, eq);
    return {group, parseFrameRange(text.substr(eq + 1), "--pose " + group + "=")};
}

SourceOptions sourceOptions(const Config& config, bool live) {
    SourceOptions o;
    o.layout = &config.layout;
    o.width = config.camera.width;
    o.height = config.camera.height;
    o.fps = config.camera.fps;
    o.realtime = live;
    o.loop = live;
    return o;
}

std::unique_ptr<FrameSource> openOfflineInput(const Config& config, const std::string& spec) {
    auto source = openSource(spec, sourceOptions(config, false));
    const SourceInfo& info = source->info();
    if (info.width != config.camera.width || info.height != config.camera.height) {
        throw Error(spec + ": frames are " + std::to_string(info.width) + "x" +
                    std::to_string(info.height) + " but " +
                    (config.path.empty() ? std::string("the config") : config.path) + " says " +
                    std::to_string(config.camera.width) + "x" +
                    std::to_string(config.camera.height));
    }
    return source;
}

Profile calibrateFromSource(const Config& config, FrameSource& source, const FrameRange& rest,
                            const std::vector<FrameRange>& group_ranges,
                            const std::vector<FrameRange>& eye_ranges, Progress* progress) {
    const Layout& layout = config.layout;
    if (group_ranges.size() != layout.groups.size()) {
        throw Error("calibration needs one range per group");
    }
    const bool eye_steps = !layout.eyes.empty() && !eye_ranges.empty();
    if (eye_steps && eye_ranges.size() != static_cast<std::size_t>(kEyeStepCount)) {
        throw Error("eye calibration needs a range for each of the seven eye steps");
    }
    int last = rest.last;
    for (const FrameRange& r : group_ranges) last = std::max(last, r.last);
    if (eye_steps) {
        for (const FrameRange& r : eye_ranges) last = std::max(last, r.last);
    }

    const auto lens = makeLens(config.camera);
    Pipeline pipeline(layout, config.pipeline, lens.get());
    FrameResult result = pipeline.makeResult();
    PoseAccumulator rest_acc(layout.markers.size());
    std::vector<PoseAccumulator> group_acc(layout.groups.size(),
                                           PoseAccumulator(layout.markers.size()));
    // With rigid markers, poses are captured without the helmet's slip against the rest pose
    // (PoseAccumulator::addWithoutSlip), which needs the rest pose first: their frames are
    // kept until the input has been read (a few hundred frames of marker positions).
    const std::vector<char> rigid = rigidMarkers(layout);
    const bool deslip = std::find(rigid.begin(), rigid.end(), 1) != rigid.end();
    std::vector<std::pair<std::size_t, std::vector<MarkerObservation>>> kept;
    // The eyes' observations of the rest and of each eye step, with the frame's markers (for
    // the slip against the rest pose, known at the end).
    struct EyeFrame {
        int step;  // -1 rest
        std::vector<EyeObservation> eyes;
        std::vector<MarkerObservation> markers;
    };
    std::vector<EyeFrame> eye_frames;
    FrameView frame;
    int i = 0;
    for (; i <= last; ++i) {
        const ReadStatus st = source.read(frame);
        if (st == ReadStatus::Truncated) {
            throw Error(source.info().description + ": frame " + std::to_string(i) +
                        " is truncated (the file ends inside it)");
        }
        if (st == ReadStatus::BadFrame) {
            throw Error(source.info().description + ": frame " + std::to_string(i) +
                        " cannot be decoded");
        }
        if (st == ReadStatus::End) break;
        pipeline.process(frame, result);
        // The profile is in undistorted space (the same as the markers without a lens).
        if (inRange(i, rest)) {
            rest_acc.add(result.undistorted);
            if (!layout.eyes.empty()) eye_frames.push_back({-1, result.eyes, {}});
        }
        if (eye_steps) {
            for (int k = 0; k < kEyeStepCount; ++k) {
                if (inRange(i, eye_ranges[static_cast<std::size_t>(k)])) {
                    eye_frames.push_back({k, result.eyes, deslip ? result.undistorted
                                                                 : std::vector<MarkerObservation>{}});
                }
            }
        }
        for (std::size_t g = 0; g < group_ranges.size(); ++g) {
            if (!inRange(i, group_ranges[g])) continue;
            if (deslip) {
                kept.emplace_back(g, result.undistorted);
            } else {
                group_acc[g].add(result.undistorted);
            }
        }
        if (progress != nullptr) progress->update(i + 1);
    }
    if (progress != nullptr) progress->finish(i);
    auto check = [&](const PoseAccumulator& acc, const FrameRange& r, const std::string& what) {
        if (i <= r.last) {
            throw Error(what + " " + rangeText(r) + ": the input has only " + std::to_string(i) +
                        " frames");
        }
        for (std::size_t m = 0; m < layout.markers.size(); ++m) {
            if (acc.tracked(m) == 0) {
                throw Error(what + " " + rangeText(r) + ": marker \"" + layout.markers[m].name +
                            "\" was not found in any of its frames");
            }
        }
    };
    check(rest_acc, rest, "--rest");
    const std::vector<Vec2> rest_pose = rest_acc.mean();
    for (const auto& [g, markers] : kept) group_acc[g].addWithoutSlip(markers, rest_pose, rigid);
    std::vector<std::vector<Vec2>> poses;
    for (std::size_t g = 0; g < group_ranges.size(); ++g) {
        check(group_acc[g], group_ranges[g], "--pose " + layout.groups[g].name + "=");
        poses.push_back(group_acc[g].mean());
    }
    Profile profile = makeProfile(layout, rest_pose, std::move(poses));
    profile.lens = lensFingerprint(config.camera.lens);
    if (layout.eyes.empty()) return profile;
    // The eyes: the rest sample, then each eye step's, its slip against the rest pose undone.
    std::vector<EyeProfile> eyes(layout.eyes.size());
    std::vector<Vec2> positions(layout.markers.size());
    std::vector<char> use(layout.markers.size());
    for (int step = -1; step < (eye_steps ? kEyeStepCount : 0); ++step) {
        EyeAccumulator acc(layout.eyes.size(), 0);
        for (const EyeFrame& f : eye_frames) {
            if (f.step != step) continue;
            Similarity slip;
            if (!f.markers.empty()) {
                for (std::size_t m = 0; m < positions.size(); ++m) {
                    positions[m] = f.markers[m].pos;
                    use[m] = rigid[m] != 0 && !f.markers[m].lost ? 1 : 0;
                }
                slip = estimateSimilarity(rest_pose, positions, use);
            }
            acc.add(f.eyes, slip);
        }
        for (std::size_t e = 0; e < eyes.size(); ++e) {
            eyes[e].side = layout.eyes[e].side;
            (step < 0 ? eyes[e].rest : eyes[e].steps[static_cast<std::size_t>(step)]) =
                acc.sample(e);
        }
    }
    attachEyes(profile, layout, std::move(eyes));
    return profile;
}

std::string qualitySummary(const Profile& profile) {
    std::ostringstream out;
    char buf[256];
    for (const RegionQuality& q : profile.quality.regions) {
        std::snprintf(buf, sizeof buf,
                      "region \"%s\": %d markers, %d blendshapes, condition %.1f, smallest "
                      "singular value %.2f px\n",
                      q.region.c_str(), q.markers, q.blendshapes, q.condition, q.sigma_min);
        out << buf;
    }
    for (const BasisPair& p : profile.quality.pairs) {
        std::snprintf(buf, sizeof buf, "%s pair in \"%s\": %s / %s (cosine %.3f)\n",
                      p.opposing() ? "opposing" : "PARALLEL", p.region.c_str(), p.a.c_str(),
                      p.b.c_str(), p.cosine);
        out << buf;
    }
    for (const std::string& w : profile.quality.warnings) out << "warning: " << w << "\n";
    return out.str();
}

void checkProfileFits(const Profile& profile, const Config& config, const std::string& path) {
    checkProfileMatches(profile, config.layout, path, config.camera.width, config.camera.height);
    checkProfileLens(profile, lensFingerprint(config.camera.lens), path);
}

}  // namespace facebox
