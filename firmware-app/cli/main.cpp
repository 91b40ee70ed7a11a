// facebox: one binary, subcommands (SPEC section 2).
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <cstdio>
#include <exception>

#include "firmware-app/cli/commands.hpp"
#include "pipeline/error.hpp"

int main(int argc, char** argv) {
    // Logs go to stderr (journald keeps them); stdout carries command output only.
    spdlog::set_default_logger(spdlog::stderr_color_mt("facebox"));
    CLI::App app{"facebox - headless facial motion capture appliance"};
    app.require_subcommand(1);
    int exit_code = facebox::kExitOk;
    facebox::addRunCommand(app, exit_code);
    facebox::addCalibrateCommand(app, exit_code);
    facebox::addReplayCommand(app, exit_code);
    facebox::addCheckConfigCommand(app, exit_code);
    facebox::addSynthCommand(app, exit_code);
    facebox::addBenchCommand(app, exit_code);
    facebox::addDevicesCommand(app, exit_code);
    facebox::addLensCommand(app, exit_code);
    facebox::addDiscoverCommand(app, exit_code);
    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        const int rc = app.exit(e);
        return rc == 0 ? facebox::kExitOk : facebox::kExitUsage;
    } catch (const facebox::Error& e) {
        std::fprintf(stderr, "facebox: %s\n", e.what());
        return facebox::kExitBadInput;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "facebox: internal error: %s\n", e.what());
        return 3;
    }
    return exit_code;
}
