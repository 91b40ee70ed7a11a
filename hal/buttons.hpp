// The button panel of the box: REST, POSE and RECORD buttons and one status LED (SPEC
// section 4), behind one small interface with two backends:
//   openGpioPanel()   the real one, libgpiod on a GPIO chip (hal/gpio_panel.cpp);
//   FakeButtonPanel   in tests (tests/support/fake_button_panel): raw edges injected with times.
// Both debounce and tell press from hold with the same pure logic (hal/button_logic.hpp), so
// the daemon sees ButtonEvents, never edges.
//
// Driving it from the daemon's loop (all times CLOCK_MONOTONIC ns, monotonicNowNs()):
//   poll panel.fd() for POLLIN             -> panel.onReadable(now, events)
//   wake at panel.nextDeadlineNs()         -> panel.onTick(now, events)   (debounce, hold timers)
//   the LED: LedPattern led; led.set(state, step, now); panel.setLed(led.levelAt(now)),
//            waking again at led.nextChangeNs(now)
// Calling onTick more often than needed is harmless. A panel is used from one thread.
#pragma once

#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "hal/gpio_config.hpp"
#include "hal/button_logic.hpp"
#include "hal/clock.hpp"  // monotonicNowNs: the clock of GPIO event timestamps

namespace facebox {

// Why a panel could not be opened, or stopped working.
enum class PanelError {
    None,
    NoChip,      // no GPIO chip by that name, path, label or number
    NoAccess,    // the chip exists but this user may not open it (group gpio / udev rule)
    NoSuchLine,  // a configured line offset is past the chip's last line
    LineBusy,    // a line is already requested by another consumer (EBUSY)
    Failed,      // any other request failure
    DeviceLost,  // at runtime: reading a line failed (chip removed); the panel goes quiet
};

std::string_view panelErrorName(PanelError error);

class ButtonPanel {
public:
    virtual ~ButtonPanel() = default;

    // Readable when edges are waiting; -1 if the backend has nothing to poll.
    [[nodiscard]] virtual int fd() const = 0;
    // Reads the waiting edges and appends the resulting events, in time order.
    virtual void onReadable(std::int64_t now_ns, std::vector<ButtonEvent>& out) = 0;
    // Lets time pass: debounce windows close, hold timers fire.
    virtual void onTick(std::int64_t now_ns, std::vector<ButtonEvent>& out) = 0;
    // When onTick next has something to do; kNoDeadline if nothing is pending.
    [[nodiscard]] virtual std::int64_t nextDeadlineNs() const = 0;
    // Drives the LED line (writes only on a change, so call it as often as convenient).
    virtual void setLed(bool on) = 0;

    // For logs and status: "gpiochip0 lines rest 17, pose 27, record 22, led 23".
    [[nodiscard]] virtual std::string description() const = 0;
    // None while working; DeviceLost (with a message) once a line failed at runtime.
    [[nodiscard]] virtual PanelError error() const = 0;
    [[nodiscard]] virtual std::string errorMessage() const = 0;
};

// The debounce and active-low settings of [gpio], with SPEC's hold times.
ButtonTiming buttonTiming(const GpioConfig& config);

struct PanelOpenResult {
    std::unique_ptr<ButtonPanel> panel;  // nullptr on failure
    PanelError error = PanelError::None;
    // Failure: why, naming chip and line. Success: may still hold a note worth logging
    // (e.g. the chip refused the internal pull-up).
    std::string message;
};

// Opens the buttons and LED on config.chip ("gpiochip0", "/dev/gpiochip0", a chip label or
// number), consumer name "facebox". Never throws for a missing or busy device: the daemon
// runs without buttons then.
PanelOpenResult tryOpenGpioPanel(const GpioConfig& config, const ButtonTiming& timing);
// Same, shaped for the daemon: nullptr + warning on failure; warning may be non-empty on
// success too (log it).
std::unique_ptr<ButtonPanel> openGpioPanel(const GpioConfig& config, std::string& warning);

}  // namespace facebox
