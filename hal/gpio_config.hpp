// The GPIO panel's settings ([gpio] of facebox.toml: chip, lines, polarity, debounce) as the
// button backends take them. hal/ owns the struct; firmware-app/config fills it.
#pragma once

#include <string>

namespace facebox {

struct GpioConfig {
    std::string chip = "gpiochip0";
    int rest_line = 17;
    int pose_line = 27;
    int record_line = 22;
    int led_line = 23;
    bool active_low = true;
    int debounce_ms = 30;
};

}  // namespace facebox
