// The libgpiod button panel (hal/gpio_panel.cpp). On a machine without GPIO (the build
// machines) only the soft failure is testable: a missing chip gives no panel and a warning
// naming it. GpioSim.* drives the real backend, unchanged, on a gpio-sim chip; it needs root,
// configfs at /sys/kernel/config and the gpio-sim module (the VM harness, docs/HARDWARE.md)
// and skips anywhere else. It has not run yet: no machine here has gpio-sim.
#include <poll.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "hal/buttons.hpp"

namespace facebox {
namespace {

constexpr std::int64_t kMs = 1'000'000;
constexpr std::int64_t kSec = 1000 * kMs;

// --- the libgpiod backend without GPIO ----------------------------------------------------

TEST(GpioPanel, MissingChipFailsSoftNamingIt) {
    GpioConfig config;
    config.chip = "gpiochip-facebox-test";
    std::string warning;
    const auto panel = openGpioPanel(config, warning);
    EXPECT_EQ(panel, nullptr);
    EXPECT_NE(warning.find("gpiochip-facebox-test"), std::string::npos) << warning;

    const PanelOpenResult r = tryOpenGpioPanel(config, buttonTiming(config));
    EXPECT_EQ(r.panel, nullptr);
    EXPECT_EQ(r.error, PanelError::NoChip);
}

TEST(GpioPanel, MissingChipPathFailsSoft) {
    GpioConfig config;
    config.chip = "/dev/gpiochip-facebox-test";
    std::string warning;
    EXPECT_EQ(openGpioPanel(config, warning), nullptr);
    EXPECT_NE(warning.find("/dev/gpiochip-facebox-test"), std::string::npos) << warning;
}

TEST(GpioPanel, TimingFromConfig) {
    GpioConfig config;
    config.debounce_ms = 12;
    config.active_low = false;
    const ButtonTiming t = buttonTiming(config);
    EXPECT_EQ(t.debounce_ns, 12 * kMs);
    EXPECT_FALSE(t.active_low);
    EXPECT_EQ(t.holdNs(Button::Pose), 2 * kSec);
    EXPECT_EQ(t.holdNs(Button::Rest), 3 * kSec);
    EXPECT_LE(t.holdNs(Button::Record), 0);
}

// --- the libgpiod backend against gpio-sim (VM harness only) ------------------------------

namespace fs = std::filesystem;

void writeFile(const fs::path& p, const std::string& text) {
    std::ofstream f(p);
    f << text;
    f.flush();
    if (!f) throw std::runtime_error("cannot write " + p.string());
}

std::string readFile(const fs::path& p) {
    std::ifstream f(p);
    std::string s;
    std::getline(f, s);
    return s;
}

// One simulated chip with 8 lines, removed on destruction.
class GpioSimChip {
public:
    GpioSimChip() : dir_("/sys/kernel/config/gpio-sim/facebox-test") {
        fs::create_directory(dir_);
        fs::create_directory(dir_ / "bank0");
        writeFile(dir_ / "bank0" / "num_lines", "8");
        writeFile(dir_ / "live", "1");
        chip_ = readFile(dir_ / "bank0" / "chip_name");
        device_ = readFile(dir_ / "dev_name");
    }
    ~GpioSimChip() {
        std::error_code ec;
        std::ofstream(dir_ / "live") << "0";
        fs::remove(dir_ / "bank0", ec);
        fs::remove(dir_, ec);
    }
    [[nodiscard]] const std::string& chip() const { return chip_; }
    [[nodiscard]] fs::path line(int offset) const {
        return fs::path("/sys/devices/platform") / device_ / chip_ /
               ("sim_gpio" + std::to_string(offset));
    }

private:
    fs::path dir_;
    std::string chip_;
    std::string device_;
};

bool gpioSimAvailable() {
    return geteuid() == 0 && fs::exists("/sys/kernel/config/gpio-sim");
}

// Waits for the panel's fd and feeds it, for up to `ms`.
void pump(ButtonPanel& panel, int ms, std::vector<ButtonEvent>& out) {
    const std::int64_t end = monotonicNowNs() + ms * kMs;
    for (std::int64_t now = monotonicNowNs(); now < end; now = monotonicNowNs()) {
        pollfd p{panel.fd(), POLLIN, 0};
        if (poll(&p, 1, 5) == 1) panel.onReadable(monotonicNowNs(), out);
        panel.onTick(monotonicNowNs(), out);
    }
}

TEST(GpioSim, PressHoldAndLedOnARealChip) {
    if (!gpioSimAvailable()) GTEST_SKIP() << "gpio-sim not available (needs root and the module)";
    GpioSimChip sim;
    GpioConfig config;
    config.chip = sim.chip();
    config.rest_line = 0;
    config.pose_line = 1;
    config.record_line = 2;
    config.led_line = 3;
    config.debounce_ms = 10;
    std::string warning;
    auto panel = openGpioPanel(config, warning);
    ASSERT_NE(panel, nullptr) << warning;
    std::vector<ButtonEvent> out;

    // Active low: the pull-up we request reads released; pulling down is a press.
    writeFile(sim.line(1) / "pull", "pull-down");
    pump(*panel, 200, out);
    writeFile(sim.line(1) / "pull", "pull-up");
    pump(*panel, 100, out);
    ASSERT_EQ(out.size(), 1u);
    EXPECT_EQ(out[0].button, Button::Pose);
    EXPECT_EQ(out[0].action, ButtonAction::Press);

    writeFile(sim.line(0) / "pull", "pull-down");
    pump(*panel, 3200, out);
    writeFile(sim.line(0) / "pull", "pull-up");
    pump(*panel, 100, out);
    ASSERT_EQ(out.size(), 2u);
    EXPECT_EQ(out[1].button, Button::Rest);
    EXPECT_EQ(out[1].action, ButtonAction::Hold);

    panel->setLed(true);
    EXPECT_EQ(readFile(sim.line(3) / "value"), "1");
    panel->setLed(false);
    EXPECT_EQ(readFile(sim.line(3) / "value"), "0");

    // A second panel on the same lines: busy, named, and no crash.
    const PanelOpenResult second = tryOpenGpioPanel(config, buttonTiming(config));
    EXPECT_EQ(second.panel, nullptr);
    EXPECT_EQ(second.error, PanelError::LineBusy);
    EXPECT_NE(second.message.find("facebox"), std::string::npos) << second.message;
}

}  // namespace
}  // namespace facebox
