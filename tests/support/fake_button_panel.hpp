// A button panel without hardware (test double, not part of the product): tests inject
// physical levels with their timestamps; the panel's fd (an eventfd) turns readable on
// injection, so it drives a poll loop like the real one. inject*() may be called from another
// thread; the rest from the loop's thread.
#pragma once

#include <deque>
#include <mutex>
#include <string>
#include <vector>

#include "hal/button_logic.hpp"
#include "hal/buttons.hpp"
#include "hal/fd.hpp"

namespace facebox {

class FakeButtonPanel : public ButtonPanel {
public:
    // Lines start released (physical high when active_low).
    explicit FakeButtonPanel(const ButtonTiming& timing = {}, std::int64_t start_ns = 0);
    ~FakeButtonPanel() override;
    FakeButtonPanel(const FakeButtonPanel&) = delete;
    FakeButtonPanel& operator=(const FakeButtonPanel&) = delete;

    // A raw edge: the physical level of the line at time_ns.
    void injectEdge(Button button, bool level, std::int64_t time_ns);
    // Logical helpers: the physical level that means pressed / released for this panel.
    void injectPress(Button button, std::int64_t time_ns);
    void injectRelease(Button button, std::int64_t time_ns);

    [[nodiscard]] int fd() const override { return events_.fd(); }
    void onReadable(std::int64_t now_ns, std::vector<ButtonEvent>& out) override;
    void onTick(std::int64_t now_ns, std::vector<ButtonEvent>& out) override;
    [[nodiscard]] std::int64_t nextDeadlineNs() const override { return logic_.nextDeadlineNs(); }
    void setLed(bool on) override;
    [[nodiscard]] std::string description() const override { return "fake button panel"; }
    [[nodiscard]] PanelError error() const override { return PanelError::None; }
    [[nodiscard]] std::string errorMessage() const override { return {}; }

    [[nodiscard]] bool led() const { return led_; }
    [[nodiscard]] int ledWrites() const { return led_writes_; }  // actual level changes
    [[nodiscard]] const ButtonLogic& logic() const { return logic_; }

private:
    struct RawEdge {
        Button button;
        bool level;
        std::int64_t time_ns;
    };

    ButtonLogic logic_;
    EventFd events_;  // readable while edges wait to be read
    std::mutex mutex_;
    std::deque<RawEdge> queued_;
    bool led_ = false;
    int led_writes_ = 0;
};

}  // namespace facebox
