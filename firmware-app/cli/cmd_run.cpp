// `facebox run`: the daemon (firmware-app/daemon/daemon.hpp, docs/ARCHITECTURE.md). This file only
// resolves the config and the starting profile from the command line and hands over.
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "firmware-app/cli/commands.hpp"
#include "firmware-app/config/config.hpp"
#include "firmware-app/daemon/daemon.hpp"
#include "firmware-app/net/network.hpp"
#include "firmware-app/config/default_config.hpp"
#include "firmware-app/cli/offline.hpp"
#include "firmware-app/storage/profile_io.hpp"
#include "hal/camera_source.hpp"
#include "hal/demo_source.hpp"
#include "hal/lens.hpp"
#include "pipeline/error.hpp"
#include "pipeline/pipeline.hpp"

namespace facebox {
namespace {

struct RunArgs {
    std::string config;
    std::string profile;
    bool demo = false;
    std::int64_t frames = -1;
    int every = 1;
    bool print = false;
    bool quiet = false;
    std::string record;
    bool record_set = false;
    std::string listen;
};

std::string readText(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    std::ostringstream text;
    text << in.rdbuf();
    return text.str();
}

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
        calibrateFromSource(config, *source, schedule.rest, schedule.groups,
                            schedule.eye_steps, nullptr));
    profile->name = "demo";
    return profile;
}

int runDaemon(const RunArgs& a) {
    // libcamera logs every CameraManager start at INFO/WARN; the daemon retries an absent
    // camera every second, so keep libcamera to errors unless the user asked for more.
    ::setenv("LIBCAMERA_LOG_LEVELS", "*:ERROR", 0);
    std::string path;
    Config config = resolveConfig(a.config, path);
    // "demo" and "demo:" alike: both are the demo, and the demo calibrates itself.
    const bool demo = a.demo || CameraSource::parseOrThrow(config.camera.source).isDemo();
    if (a.demo) config.camera.source = "demo:";
    if (!a.listen.empty()) config.http.listen = a.listen;
    spdlog::info("config {}: {} markers, {} blendshapes, source {}", path,
                 config.layout.markers.size(), config.layout.blendshapes.size(),
                 config.camera.source);

    DaemonOptions options;
    options.config_origin = path;
    options.config_hash =
        textHash(config.path.empty() ? std::string(defaultConfigText()) : readText(config.path));
    if (!a.profile.empty()) {
        auto profile = std::make_shared<Profile>(loadProfile(a.profile));
        checkProfileFits(*profile, config, a.profile);
        options.initial_profile = profile;
        options.initial_profile_origin = a.profile;
    } else if (demo) {
        // The demo uses a profile from profile_dir if one was calibrated live on it, else it
        // calibrates itself from its own calibration segment, so weights move on the first run.
        ProfileStore store(config.calibration.profile_dir);
        std::string warning;
        const auto active = store.activePath();
        if (!active || !loadUsableProfile(*active, config.layout, warning, config.camera.width,
                                          config.camera.height,
                                          lensFingerprint(config.camera.lens))) {
            spdlog::info("demo: calibrating from the demo's own calibration segment");
            options.initial_profile = calibrateDemo(config);
            options.initial_profile_origin = "demo self-calibration";
        }
    }
    options.max_frames = a.frames;
    options.print = !a.quiet && (a.print || ::isatty(STDOUT_FILENO) == 1);
    options.print_every = a.every;
    if (a.record_set) options.record_at_start = a.record;
    options.config = config;

    Daemon daemon(std::move(options));
    // HTTP bound and UDP outputs open before run() tells systemd READY=1.
    net::NetworkService network(daemon, config);
    network.start();
    const int rc = daemon.run();
    network.stop();
    if (daemon.shutdownStuck()) {
        spdlog::default_logger()->flush();
        std::fflush(stdout);
        std::_Exit(rc == 0 ? kExitOk : 3);  // not ~Daemon: it would wait for the stuck camera
    }
    return rc == 0 ? kExitOk : 3;
}

}  // namespace

void addRunCommand(CLI::App& app, int& exit_code) {
    auto args = std::make_shared<RunArgs>();
    CLI::App* cmd = app.add_subcommand(
        "run",
        "The capture daemon. With no camera configured, or --demo, it runs on the built-in "
        "synthetic camera and calibrates itself, so weights move on the first run.");
    cmd->add_option("--config", args->config,
                    "config file (default: /etc/facebox/facebox.toml, else the shipped default)");
    cmd->add_flag("--demo", args->demo, "use the built-in demo camera whatever the config says");
    cmd->add_option("--profile", args->profile, "calibration profile to solve with");
    cmd->add_option("--frames", args->frames, "stop after N frames (default: run until stopped)");
    cmd->add_flag("--print", args->print,
                  "print the weights of each frame on stdout (default: only on a terminal)");
    cmd->add_option("--every", args->every, "print every Nth frame's weights (default 1)")
        ->check(CLI::PositiveNumber);
    cmd->add_flag("--quiet,-q", args->quiet, "do not print weights, even on a terminal");
    cmd->add_option("--listen", args->listen,
                    "HTTP address:port instead of http.listen (\"127.0.0.1:0\": any free port)");
    CLI::Option* record = cmd->add_option("--record", args->record,
                                          "start recording a take at once (optionally named)");
    record->expected(0, 1);
    cmd->callback([args, record, &exit_code] {
        args->record_set = record->count() > 0;
        exit_code = runDaemon(*args);
    });
}

}  // namespace facebox
