// The fake button panel (see fake_button_panel.hpp).
#include "../support/fake_button_panel.hpp"

#include <array>

namespace facebox {

namespace {

// Released level of every line: high with pull-up and button to GND, low otherwise.
std::array<bool, kButtonCount> releasedLevels(const ButtonTiming& timing) {
    const bool released = timing.active_low;
    return {released, released, released};
}

}  // namespace

FakeButtonPanel::FakeButtonPanel(const ButtonTiming& timing, std::int64_t start_ns)
    : logic_(timing, releasedLevels(timing), start_ns) {}

FakeButtonPanel::~FakeButtonPanel() = default;

void FakeButtonPanel::injectEdge(Button button, bool level, std::int64_t time_ns) {
    {
        const std::lock_guard lock(mutex_);
        queued_.push_back({button, level, time_ns});
    }
    events_.signal();
}

void FakeButtonPanel::injectPress(Button button, std::int64_t time_ns) {
    injectEdge(button, !logic_.timing().active_low, time_ns);
}

void FakeButtonPanel::injectRelease(Button button, std::int64_t time_ns) {
    injectEdge(button, logic_.timing().active_low, time_ns);
}

void FakeButtonPanel::onReadable(std::int64_t now_ns, std::vector<ButtonEvent>& out) {
    events_.drain();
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
