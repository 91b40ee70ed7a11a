// The shipped default configuration (config/facebox.toml), compiled into the binary.
//
// CMake turns config/facebox.toml into a generated source in the build tree at configure time
// (and re-runs when the file changes), so `facebox synth` and the demo work wherever the
// binary is installed, with no path into the source tree. Nothing generated is committed.
#pragma once

#include <string_view>

#include "firmware-app/config/config.hpp"

namespace facebox {

// The text of config/facebox.toml as it was at build time.
std::string_view defaultConfigText();

// The default config parsed; messages name it "facebox.toml (built in)".
Config defaultConfig();

}  // namespace facebox
