// `facebox replay`: offline solve of a recording with the daemon's pipeline (SPEC section 2).
#include <cstdio>
#include <optional>

#include "firmware-app/cli/commands.hpp"
#include "firmware-app/config/config.hpp"
#include "firmware-app/storage/csv.hpp"
#include "firmware-app/cli/offline.hpp"
#include "firmware-app/storage/profile_io.hpp"
#include "hal/lens.hpp"
#include "pipeline/error.hpp"
#include "pipeline/pipeline.hpp"

namespace facebox {
namespace {

struct ReplayArgs {
    std::string config;
    std::string profile;
    std::string input;
    std::string out;
    std::string markers;
    bool quiet = false;
};

int runReplay(const ReplayArgs& a) {
    const Config config = loadConfig(a.config);
    auto profile = std::make_shared<Profile>(loadProfile(a.profile));
    checkProfileFits(*profile, config, a.profile);
    auto source = openOfflineInput(config, a.input);

    const auto lens = makeLens(config.camera);
    Pipeline pipeline(config.layout, config.pipeline, lens.get());
    pipeline.setProfile(profile, true);
    FrameResult result = pipeline.makeResult();

    // Both files appear only when the whole input was processed.
    CsvWriter weights(a.out, true);
    weights.header(weightColumns(config.layout));
    std::optional<CsvWriter> markers;
    if (!a.markers.empty()) {
        markers.emplace(a.markers, true);
        markers->header(markerColumns(config.layout));
    }
    Progress progress("replay", source->info().frames, !a.quiet);
    FrameView frame;
    std::int64_t n = 0;
    std::int64_t lost_frames = 0;
    for (;;) {
        const ReadStatus st = source->read(frame);
        if (st == ReadStatus::End) break;
        if (st == ReadStatus::Truncated) {
            throw Error(source->info().description + ": frame " + std::to_string(n) +
                        " is truncated (the file ends inside it); nothing written");
        }
        if (st == ReadStatus::BadFrame) {
            throw Error(source->info().description + ": frame " + std::to_string(n) +
                        " cannot be decoded; nothing written");
        }
        pipeline.process(frame, result);
        const double t = static_cast<double>(result.timestamp_ns) * 1e-9;
        weights.weightsRow(result.frame, t, result);
        if (markers) markers->markersRow(result.frame, t, result.markers);
        lost_frames += result.lost > 0 ? 1 : 0;
        ++n;
        progress.update(n);
    }
    progress.finish(n);
    if (n == 0) throw Error(a.input + ": no frames; nothing written");
    weights.commit();
    if (markers) markers->commit();
    if (!a.quiet) {
        std::fprintf(stderr, "replay: %lld frames, %lld with a lost marker; wrote %s%s%s\n",
                     static_cast<long long>(n), static_cast<long long>(lost_frames),
                     a.out.c_str(), a.markers.empty() ? "" : " and ", a.markers.c_str());
    }
    return kExitOk;
}

}  // namespace

void addReplayCommand(CLI::App& app, int& exit_code) {
    auto args = std::make_shared<ReplayArgs>();
    CLI::App* cmd = app.add_subcommand(
        "replay", "Offline solve of a recording with a profile; writes weights (and markers) CSV.");
    cmd->add_option("--config", args->config, "config file (facebox.toml)")->required();
    cmd->add_option("--profile", args->profile, "profile made by calibrate")->required();
    cmd->add_option("--input", args->input, "source: yuyv:PATH@WxH, a video file or an image "
                                            "pattern")->required();
    cmd->add_option("--out", args->out, "weights CSV: frame,time_s,<blendshape>...")->required();
    cmd->add_option("--markers", args->markers,
                    "markers CSV: frame,time_s,<marker>_x,<marker>_y,... (tracked positions)");
    cmd->add_flag("--quiet,-q", args->quiet, "no progress on stderr");
    cmd->callback([args, &exit_code] { exit_code = runReplay(*args); });
}

}  // namespace facebox
