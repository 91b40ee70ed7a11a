// The backend-independent part of the button panel: the config mapping and the daemon-shaped
// openGpioPanel() over tryOpenGpioPanel() (hal/gpio_panel.cpp).
#include "hal/buttons.hpp"


namespace facebox {

std::string_view panelErrorName(PanelError error) {
    switch (error) {
        case PanelError::None: return "none";
        case PanelError::NoChip: return "no GPIO chip";
        case PanelError::NoAccess: return "no access";
        case PanelError::NoSuchLine: return "no such line";
        case PanelError::LineBusy: return "line busy";
        case PanelError::Failed: return "failed";
        case PanelError::DeviceLost: return "device lost";
    }
    return "?";
}

ButtonTiming buttonTiming(const GpioConfig& config) {
    ButtonTiming t;
    t.debounce_ns = static_cast<std::int64_t>(config.debounce_ms) * 1'000'000;
    t.active_low = config.active_low;
    return t;
}

std::unique_ptr<ButtonPanel> openGpioPanel(const GpioConfig& config, std::string& warning) {
    PanelOpenResult r = tryOpenGpioPanel(config, buttonTiming(config));
    warning = std::move(r.message);
    return std::move(r.panel);
}

}  // namespace facebox
