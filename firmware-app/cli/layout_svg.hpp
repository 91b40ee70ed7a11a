#pragma once

#include <string>

#include "firmware-app/config/config.hpp"

namespace facebox {
// An SVG drawing of the layout (markers at their nominal positions, windows, regions).
std::string layoutSvg(const Config& config);
}  // namespace facebox
