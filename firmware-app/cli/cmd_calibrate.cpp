// `facebox calibrate`: offline calibration from a recorded session (SPEC section 2).
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <map>

#include "firmware-app/cli/commands.hpp"
#include "firmware-app/config/config.hpp"
#include "firmware-app/cli/offline.hpp"
#include "firmware-app/storage/profile_io.hpp"
#include "pipeline/error.hpp"
#include "pipeline/eye_solver.hpp"

namespace facebox {
namespace {

struct CalibrateArgs {
    std::string config;
    std::string input;
    std::string rest;
    std::vector<std::string> poses;
    std::string out;
    std::string name;
    bool quiet = false;
};

std::string utcNow() {
    const std::time_t t = std::time(nullptr);
    std::tm tm{};
    gmtime_r(&t, &tm);
    char buf[32];
    std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
    return buf;
}

int runCalibrate(const CalibrateArgs& a) {
    const Config config = loadConfig(a.config);
    const Layout& layout = config.layout;
    const FrameRange rest = parseFrameRange(a.rest, "--rest");
    std::map<std::string, FrameRange> given;
    std::map<int, FrameRange> eye_given;
    for (const std::string& p : a.poses) {
        auto [group, range] = parsePoseArgument(p);
        const int eye_step = eyeStepIndex(group);
        if (eye_step >= 0) {
            if (layout.eyes.empty()) {
                throw Error("--pose " + p + ": the config has no [[eye]] to calibrate");
            }
            if (!eye_given.emplace(eye_step, range).second) {
                throw Error("--pose " + p + ": eye step \"" + group + "\" given twice");
            }
            continue;
        }
        if (layout.groupIndex(group) < 0) {
            std::string known;
            for (const GroupDef& g : layout.groups) known += (known.empty() ? "" : ", ") + g.name;
            if (!layout.eyes.empty()) {
                for (int k = 0; k < kEyeStepCount; ++k) {
                    known += std::string(", ") + eyeStepName(static_cast<EyeStep>(k));
                }
            }
            throw Error("--pose " + p + ": unknown group \"" + group + "\" (groups: " + known + ")");
        }
        if (!given.emplace(group, range).second) {
            throw Error("--pose " + p + ": group \"" + group + "\" given twice");
        }
    }
    std::vector<FrameRange> ranges;
    std::string missing;
    for (const GroupDef& g : layout.groups) {
        const auto it = given.find(g.name);
        if (it == given.end()) {
            missing += (missing.empty() ? "" : ", ") + g.name;
        } else {
            ranges.push_back(it->second);
        }
    }
    if (!missing.empty()) throw Error("no --pose for group(s): " + missing);
    // The eye steps: all seven or none (then the eyes are calibrated from the rest alone).
    std::vector<FrameRange> eye_ranges;
    if (!eye_given.empty()) {
        std::string eyes_missing;
        for (int k = 0; k < kEyeStepCount; ++k) {
            const auto it = eye_given.find(k);
            if (it == eye_given.end()) {
                eyes_missing += (eyes_missing.empty() ? "" : ", ") +
                                std::string(eyeStepName(static_cast<EyeStep>(k)));
            } else {
                eye_ranges.push_back(it->second);
            }
        }
        if (!eyes_missing.empty()) {
            throw Error("no --pose for eye step(s): " + eyes_missing +
                        " (give all seven eye steps, or none)");
        }
    }

    auto source = openOfflineInput(config, a.input);
    int last = rest.last;
    for (const FrameRange& r : ranges) last = std::max(last, r.last);
    for (const FrameRange& r : eye_ranges) last = std::max(last, r.last);
    Progress progress("calibrate", last + 1, !a.quiet);
    Profile profile = calibrateFromSource(config, *source, rest, ranges, eye_ranges, &progress);
    profile.name = a.name.empty() ? std::filesystem::path(a.out).stem().string() : a.name;
    profile.created_utc = utcNow();
    saveProfile(profile, a.out);
    std::printf("wrote %s\n%s", a.out.c_str(), qualitySummary(profile).c_str());
    return kExitOk;
}

}  // namespace

void addCalibrateCommand(CLI::App& app, int& exit_code) {
    auto args = std::make_shared<CalibrateArgs>();
    CLI::App* cmd = app.add_subcommand(
        "calibrate",
        "Offline calibration from a recorded session: tracks the input from frame 0, averages "
        "the rest range and each group's range, writes a profile.");
    cmd->add_option("--config", args->config, "config file (facebox.toml)")->required();
    cmd->add_option("--input", args->input, "source: yuyv:PATH@WxH, a video file or an image "
                                            "pattern")->required();
    cmd->add_option("--rest", args->rest, "frames of the rest pose, FIRST-LAST (inclusive)")
        ->required();
    cmd->add_option("--pose", args->poses,
                    "GROUP=FIRST-LAST, once per group of the config; with [[eye]]s also the "
                    "eye steps eyes_look_left, eyes_look_right, eyes_look_up, eyes_look_down, "
                    "eyes_closed, eyes_wide, eyes_squint (all seven, or none: the eyes are "
                    "then calibrated from the rest alone)")->required();
    cmd->add_option("--out", args->out, "profile to write (JSON)")->required();
    cmd->add_option("--name", args->name, "profile name (default: the file name)");
    cmd->add_flag("--quiet,-q", args->quiet, "no progress on stderr");
    cmd->callback([args, &exit_code] { exit_code = runCalibrate(*args); });
}

}  // namespace facebox
