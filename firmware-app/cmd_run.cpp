// `facebox run`: the daemon. This first version runs the pipeline on the configured source
// (or the built-in demo camera) and prints the weights of every frame to the terminal; the
// live cameras, buttons, network and status page arrive with the daemon and network issues.
#include <spdlog/spdlog.h>

#include <algorithm>
#include <atomic>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <numeric>

#include "firmware-app/commands.hpp"
#include "firmware-app/config.hpp"
#include "firmware-app/default_config.hpp"
#include "firmware-app/offline.hpp"
#include "firmware-app/profile_io.hpp"
#include "hal/demo_source.hpp"
#include "pipeline/error.hpp"
#include "pipeline/pipeline.hpp"

namespace facebox {
namespace {

std::atomic<bool> g_stop{false};

void onSignal(int /*sig*/) { g_stop.store(true); }

struct RunArgs {
    std::string config;
    std::string profile;
    bool demo = false;
    std::int64_t frames = -1;
    int every = 1;
    bool quiet = false;
};

// --config, else the installed /etc/facebox/facebox.toml, else the built-in default.
Config resolveConfig(const std::string& given, std::string& origin) {
    origin = given;
    if (origin.empty() && std::filesystem::exists("/etc/facebox/facebox.toml")) {
        origin = "/etc/facebox/facebox.toml";
    }
    if (!origin.empty()) return loadConfig(origin);
    origin = "built-in default";
    return defaultConfig();
}

// The demo calibrates itself from the calibration segment of its own (non-looping) session.
std::shared_ptr<Profile> calibrateDemo(const Config& config) {
    auto source = openSource("demo:", sourceOptions(config, false));
    const SynthSchedule& schedule = demoSession(*source)->schedule();
    auto profile = std::make_shared<Profile>(
        calibrateFromSource(config, *source, schedule.rest, schedule.groups, nullptr));
    profile->name = "demo";
    return profile;
}

void printFrame(const Layout& layout, const FrameResult& r, std::vector<int>& order) {
    std::iota(order.begin(), order.end(), 0);
    const auto top = std::min<std::size_t>(5, order.size());
    std::partial_sort(order.begin(), order.begin() + static_cast<std::ptrdiff_t>(top), order.end(),
                      [&](int a, int b) { return r.weights[a] > r.weights[b]; });
    std::printf("frame %6llu  t %8.3f s  lost %2d |", static_cast<unsigned long long>(r.frame),
                static_cast<double>(r.timestamp_ns) * 1e-9, r.lost);
    for (std::size_t k = 0; k < top; ++k) {
        const int i = order[k];
        if (r.weights[i] < 0.02F) break;
        std::printf("  %s %.2f", layout.blendshapes[i].name.c_str(), r.weights[i]);
    }
    std::printf("\n");
    std::fflush(stdout);
}

int runDaemon(const RunArgs& a) {
    std::string path;
    Config config = resolveConfig(a.config, path);
    const bool demo = a.demo || config.camera.source == "demo:";
    if (a.demo) config.camera.source = "demo:";
    spdlog::info("config {}: {} markers, {} blendshapes, source {}", path,
                 config.layout.markers.size(), config.layout.blendshapes.size(),
                 config.camera.source);

    std::shared_ptr<Profile> profile;
    if (!a.profile.empty()) {
        profile = std::make_shared<Profile>(loadProfile(a.profile));
        checkProfileMatches(*profile, config.layout, a.profile);
    } else if (demo) {
        spdlog::info("demo: no profile given, calibrating from the demo's own calibration segment");
        profile = calibrateDemo(config);
        for (const std::string& w : profile->quality.warnings) spdlog::warn("profile: {}", w);
    } else {
        spdlog::warn("no profile: tracking only, weights stay 0 (calibrate first)");
    }

    auto source = openSource(config.camera.source, sourceOptions(config, true));
    spdlog::info("source: {}", source->info().description);
    Pipeline pipeline(config.layout, config.pipeline);
    pipeline.setProfile(profile, true);
    FrameResult result = pipeline.makeResult();
    std::vector<int> order(config.layout.blendshapes.size());

    struct sigaction sa {};
    sa.sa_handler = onSignal;
    sigaction(SIGINT, &sa, nullptr);
    sigaction(SIGTERM, &sa, nullptr);
    FrameView frame;
    std::int64_t n = 0;
    while (!g_stop.load() && (a.frames < 0 || n < a.frames)) {
        const ReadStatus st = source->read(frame);
        if (st == ReadStatus::End) break;
        if (st != ReadStatus::Ok) {
            spdlog::warn("source: frame {} unusable, skipped", n);
            continue;
        }
        pipeline.process(frame, result);
        ++n;
        if (!a.quiet && (n % a.every) == 0) printFrame(config.layout, result, order);
    }
    spdlog::info("stopped after {} frames", n);
    return kExitOk;
}

}  // namespace

void addRunCommand(CLI::App& app, int& exit_code) {
    auto args = std::make_shared<RunArgs>();
    CLI::App* cmd = app.add_subcommand(
        "run", "The capture daemon. With no camera configured, or --demo, it runs on the built-in "
               "synthetic camera and calibrates itself, so weights move on the first run.");
    cmd->add_option("--config", args->config,
                    "config file (default: /etc/facebox/facebox.toml, else the shipped default)");
    cmd->add_flag("--demo", args->demo, "use the built-in demo camera whatever the config says");
    cmd->add_option("--profile", args->profile, "calibration profile to solve with");
    cmd->add_option("--frames", args->frames, "stop after N frames (default: run until stopped)");
    cmd->add_option("--every", args->every, "print every Nth frame's weights (default 1)")
        ->check(CLI::PositiveNumber);
    cmd->add_flag("--quiet,-q", args->quiet, "do not print weights");
    cmd->callback([args, &exit_code] { exit_code = runDaemon(*args); });
}

}  // namespace facebox
