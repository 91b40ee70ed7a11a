// `facebox check-config FILE [--svg OUT.svg]`: validate a config and print what it describes
// (SPEC section 2). A bad config throws ConfigError ("FILE:LINE: ..."); main prints it, exit 1.
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <memory>

#include "firmware-app/cli/commands.hpp"
#include "firmware-app/config/config.hpp"
#include "firmware-app/cli/layout_svg.hpp"
#include "pipeline/error.hpp"

namespace facebox {
namespace {

struct CheckConfigArgs {
    std::string file;
    std::string svg;
};

void writeText(const std::string& path, const std::string& text) {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    if (!out) throw Error(path + ": cannot write: " + std::strerror(errno));
    out << text;
    out.close();
    if (!out) throw Error(path + ": write failed: " + std::strerror(errno));
}

int runCheckConfig(const CheckConfigArgs& a) {
    const Config config = loadConfig(a.file);
    if (!a.svg.empty()) writeText(a.svg, layoutSvg(config));
    std::fputs(configSummary(config).c_str(), stdout);
    if (!a.svg.empty()) std::printf("wrote %s\n", a.svg.c_str());
    return kExitOk;
}

}  // namespace

void addCheckConfigCommand(CLI::App& app, int& exit_code) {
    auto args = std::make_shared<CheckConfigArgs>();
    CLI::App* cmd = app.add_subcommand(
        "check-config",
        "Validate a config file (docs/CONFIG.md) and print its layout: markers per region, "
        "groups and their blendshapes, outputs. On an error prints FILE:LINE: message and "
        "exits 1.");
    cmd->add_option("FILE", args->file, "config file (facebox.toml)")->required();
    cmd->add_option("--svg", args->svg,
                    "also draw the layout (markers at their nominal positions) into this SVG file");
    cmd->callback([args, &exit_code] { exit_code = runCheckConfig(*args); });
}

}  // namespace facebox
