// The backend-independent part of the button panel: the fake panel for tests, the config
// mapping and the daemon-shaped openGpioPanel() over tryOpenGpioPanel() (hal/gpio_panel.cpp).
#include "hal/buttons.hpp"

#include <sys/eventfd.h>
#include <unistd.h>

#include <cerrno>
#include <ctime>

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

// --- FakeButtonPanel ---------------------------------------------------------------------

namespace {

// Released level of every line: high with pull-up and button to GND, low otherwise.
std::array<bool, kButtonCount> releasedLevels(const ButtonTiming& timing) {
    const bool released = timing.active_low;
    return {released, released, released};
}

}  // namespace

FakeButtonPanel::FakeButtonPanel(const ButtonTiming& timing, std::int64_t start_ns)
    : logic_(timing, releasedLevels(timing), start_ns) {
    // Without an eventfd the panel still works when onReadable/onTick are called directly.
    event_fd_ = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
}

FakeButtonPanel::~FakeButtonPanel() {
    if (event_fd_ >= 0) close(event_fd_);
}

void FakeButtonPanel::injectEdge(Button button, bool level, std::int64_t time_ns) {
    {
        const std::lock_guard lock(mutex_);
        queued_.push_back({button, level, time_ns});
    }
    if (event_fd_ >= 0) {
        const std::uint64_t one = 1;
        // A full counter (never in practice) still leaves the fd readable: nothing is lost.
        [[maybe_unused]] const ssize_t n = write(event_fd_, &one, sizeof one);
    }
}

void FakeButtonPanel::injectPress(Button button, std::int64_t time_ns) {
    injectEdge(button, !logic_.timing().active_low, time_ns);
}

void FakeButtonPanel::injectRelease(Button button, std::int64_t time_ns) {
    injectEdge(button, logic_.timing().active_low, time_ns);
}

void FakeButtonPanel::onReadable(std::int64_t now_ns, std::vector<ButtonEvent>& out) {
    if (event_fd_ >= 0) {
        std::uint64_t count = 0;
        [[maybe_unused]] const ssize_t n = read(event_fd_, &count, sizeof count);
    }
    std::deque<RawEdge> edges;
    {
        const std::lock_guard lock(mutex_);
        edges.swap(queued_);
    }
    const std::size_t from = out.size();
    for (const RawEdge& e : edges) logic_.edge(e.button, e.level, e.time_ns, out);
    logic_.advance(now_ns, out);
    orderByTime(out, from);
}

void FakeButtonPanel::onTick(std::int64_t now_ns, std::vector<ButtonEvent>& out) {
    logic_.advance(now_ns, out);
}

void FakeButtonPanel::setLed(bool on) {
    if (on == led_) return;
    led_ = on;
    ++led_writes_;
}

}  // namespace facebox
