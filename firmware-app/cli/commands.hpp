// The facebox subcommands. Each add*Command() registers one CLI11 subcommand with its options
// and --help; its callback does the work and stores the exit code in `exit_code`.
// Exit codes: 0 ok, 1 bad input (a facebox::Error thrown by the callback; main prints it as
// one line), 2 usage (CLI11 parse errors).
#pragma once

#include <CLI/CLI.hpp>

namespace facebox {

inline constexpr int kExitOk = 0;
inline constexpr int kExitBadInput = 1;
inline constexpr int kExitUsage = 2;

void addCheckConfigCommand(CLI::App& app, int& exit_code);
void addCalibrateCommand(CLI::App& app, int& exit_code);
void addReplayCommand(CLI::App& app, int& exit_code);
void addSynthCommand(CLI::App& app, int& exit_code);
void addRunCommand(CLI::App& app, int& exit_code);
void addBenchCommand(CLI::App& app, int& exit_code);
void addDevicesCommand(CLI::App& app, int& exit_code);
void addLensCommand(CLI::App& app, int& exit_code);
void addDiscoverCommand(CLI::App& app, int& exit_code);

}  // namespace facebox
