// The real button panel: REST, POSE, RECORD and the status LED on a GPIO chip, through
// libgpiod 1.6 (Debian 12). Every libgpiod call of facebox is in this one file, so moving to
// the 2.x API (gpiod_request_config / gpiod_line_config / gpiod_edge_event_buffer, one request
// for all lines with one fd) only rewrites this file; buttons.hpp does not change.
//
// What it does: opens the chip by name, path, label or number (gpiod_chip_open_lookup),
// requests the three button lines for both-edge events as consumer "facebox" with the internal
// pull-up (active_low) or pull-down (active high) when the chip accepts a bias, and the LED
// line as an output (active high, starts off). The daemon polls one fd: an epoll fd over the
// three line event fds. Edges are read with their kernel timestamps and go through the shared
// debounce and press/hold logic (button_logic.hpp).
//
// Fails soft: no chip, no access, a line past the chip's end or a line in use gives no panel
// and a message naming the chip and the line; a line that fails at runtime (chip removed)
// is dropped from the poll set and reported through error(), the rest keeps working.
// Nothing here needs real hardware to be tested but a chip: gpio-sim in a VM drives it
// unchanged (docs/HARDWARE.md); the build machines have none.
#include <fcntl.h>
#include <gpiod.h>
#include <sys/epoll.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <cstring>
#include <memory>
#include <string>
#include <utility>

#include "hal/buttons.hpp"

namespace facebox {

namespace {

constexpr const char* kConsumer = "facebox";
constexpr std::int64_t kSecond = 1'000'000'000;
constexpr int kEventBatch = 16;  // the kernel's per-line event FIFO (uAPI v1) holds 16

struct ChipCloser {
    void operator()(gpiod_chip* chip) const { gpiod_chip_close(chip); }
};
using ChipHandle = std::unique_ptr<gpiod_chip, ChipCloser>;

// A requested line, released on destruction. gpiod_chip_close() frees the line objects, so a
// LineHandle must die before its chip (GpioPanel declares the chip first).
class LineHandle {
public:
    LineHandle() = default;
    explicit LineHandle(gpiod_line* line) : line_(line) {}
    ~LineHandle() {
        if (line_ != nullptr) gpiod_line_release(line_);
    }
    LineHandle(LineHandle&& o) noexcept : line_(std::exchange(o.line_, nullptr)) {}
    LineHandle& operator=(LineHandle&& o) noexcept {
        std::swap(line_, o.line_);
        return *this;
    }
    [[nodiscard]] gpiod_line* get() const { return line_; }

private:
    gpiod_line* line_ = nullptr;
};

class UniqueFd {
public:
    UniqueFd() = default;
    explicit UniqueFd(int fd) : fd_(fd) {}
    ~UniqueFd() {
        if (fd_ >= 0) close(fd_);
    }
    UniqueFd(UniqueFd&& o) noexcept : fd_(std::exchange(o.fd_, -1)) {}
    UniqueFd& operator=(UniqueFd&& o) noexcept {
        std::swap(fd_, o.fd_);
        return *this;
    }
    [[nodiscard]] int get() const { return fd_; }

private:
    int fd_ = -1;
};

struct LineSpec {
    const char* role;  // "REST", ..., "LED": how the stage hand's wiring calls it
    int offset;
};

std::string lineText(const LineSpec& spec, const std::string& chip) {
    return "GPIO line " + std::to_string(spec.offset) + " (" + spec.role + ") on " + chip;
}

// Kernels before 5.7 stamp uAPI v1 events with CLOCK_REALTIME; an event can also be stamped a
// moment after the loop took `now`. In both cases the read time is the best estimate.
std::int64_t eventTimeNs(const timespec& ts, std::int64_t now_ns) {
    const std::int64_t t = static_cast<std::int64_t>(ts.tv_sec) * kSecond + ts.tv_nsec;
    if (t > now_ns || now_ns - t > 10 * kSecond) return now_ns;
    return t;
}

class GpioPanel final : public ButtonPanel {
public:
    GpioPanel(ChipHandle chip, std::array<LineHandle, kButtonCount> buttons, LineHandle led,
              UniqueFd epoll, const ButtonTiming& timing,
              std::array<bool, kButtonCount> levels, std::string chip_name,
              std::array<LineSpec, kButtonCount + 1> specs, std::int64_t now_ns)
        : chip_(std::move(chip)),
          buttons_(std::move(buttons)),
          led_(std::move(led)),
          epoll_(std::move(epoll)),
          logic_(timing, levels, now_ns),
          chip_name_(std::move(chip_name)),
          specs_(specs) {}
    // A released output line keeps its level: leave the LED dark when facebox stops.
    ~GpioPanel() override {
        if (led_.get() != nullptr && led_level_) gpiod_line_set_value(led_.get(), 0);
    }
    GpioPanel(const GpioPanel&) = delete;
    GpioPanel& operator=(const GpioPanel&) = delete;

    [[nodiscard]] int fd() const override { return epoll_.get(); }

    void onReadable(std::int64_t now_ns, std::vector<ButtonEvent>& out) override {
        const std::size_t from = out.size();
        epoll_event ready[kButtonCount];
        const int n = epoll_wait(epoll_.get(), ready, static_cast<int>(kButtonCount), 0);
        for (int i = 0; i < n; ++i) {
            const std::size_t index = ready[i].data.u32;
            if (lost_[index]) continue;
            drainLine(index, now_ns, out);
            // Hung up with nothing left to read: the line is gone, or the loop would spin.
            if (!lost_[index] && (ready[i].events & (EPOLLERR | EPOLLHUP)) != 0) {
                lineLost(index, ENODEV, now_ns);
            }
        }
        logic_.advance(now_ns, out);
        orderByTime(out, from);
    }

    void onTick(std::int64_t now_ns, std::vector<ButtonEvent>& out) override {
        logic_.advance(now_ns, out);
    }

    [[nodiscard]] std::int64_t nextDeadlineNs() const override { return logic_.nextDeadlineNs(); }

    void setLed(bool on) override {
        if (led_.get() == nullptr || on == led_level_) return;
        if (gpiod_line_set_value(led_.get(), on ? 1 : 0) < 0) {
            fail(lineText(specs_[kButtonCount], chip_name_) +
                 " could not be set: " + std::strerror(errno) + "; the LED is off from now on");
            led_ = LineHandle();  // stop retrying a dead line every tick
            return;
        }
        led_level_ = on;
    }

    [[nodiscard]] std::string description() const override {
        std::string d = chip_name_ + " lines";
        for (const LineSpec& s : specs_) {
            d += std::string(" ") + s.role + " " + std::to_string(s.offset);
        }
        d += logic_.timing().active_low ? ", active low" : ", active high";
        d += ", debounce " + std::to_string(logic_.timing().debounce_ns / 1'000'000) + " ms";
        return d;
    }

    [[nodiscard]] PanelError error() const override { return error_; }
    [[nodiscard]] std::string errorMessage() const override { return error_message_; }

private:
    void drainLine(std::size_t index, std::int64_t now_ns, std::vector<ButtonEvent>& out) {
        const auto button = static_cast<Button>(index);
        gpiod_line* line = buttons_[index].get();
        gpiod_line_event events[kEventBatch];
        // Bounded: a line bouncing faster than we read must not keep the loop here.
        for (int round = 0; round < 8; ++round) {
            const int n = gpiod_line_event_read_multiple(line, events, kEventBatch);
            if (n < 0) {
                if (errno == EINTR) continue;
                if (errno == EAGAIN || errno == EWOULDBLOCK) break;
                lineLost(index, errno, now_ns);
                return;
            }
            for (int k = 0; k < n; ++k) {
                const bool level = events[k].event_type == GPIOD_LINE_EVENT_RISING_EDGE;
                logic_.edge(button, level, eventTimeNs(events[k].ts, now_ns), out);
            }
            if (n < kEventBatch) break;
        }
        // The FIFO drops edges when it overflows (a long bounce while the loop was busy);
        // the line's level now is the truth, so a lost final edge cannot leave a button
        // "held" and fire a false Hold.
        const int value = gpiod_line_get_value(line);
        if (value >= 0 && (value != 0) != logic_.rawLevel(button)) {
            logic_.edge(button, value != 0, now_ns, out);
        }
    }

    void lineLost(std::size_t index, int err, std::int64_t now_ns) {
        lost_[index] = true;
        const int fd = gpiod_line_event_get_fd(buttons_[index].get());
        if (fd >= 0) epoll_ctl(epoll_.get(), EPOLL_CTL_DEL, fd, nullptr);
        // Forget a half-seen press so no hold fires for a button that can no longer be read.
        logic_.reset(static_cast<Button>(index), logic_.timing().active_low, now_ns);
        fail(lineText(specs_[index], chip_name_) + " failed: " + std::strerror(err) +
             "; that button is off");
    }

    void fail(const std::string& message) {
        error_ = PanelError::DeviceLost;
        if (!error_message_.empty()) error_message_ += "; ";
        error_message_ += message;
    }

    ChipHandle chip_;  // first member: closed last, after its lines are released
    std::array<LineHandle, kButtonCount> buttons_;
    LineHandle led_;
    UniqueFd epoll_;
    ButtonLogic logic_;
    std::string chip_name_;
    std::array<LineSpec, kButtonCount + 1> specs_;
    std::array<bool, kButtonCount> lost_{};
    bool led_level_ = false;
    PanelError error_ = PanelError::None;
    std::string error_message_;
};

PanelOpenResult failure(PanelError error, std::string message) {
    PanelOpenResult r;
    r.error = error;
    r.message = "no buttons: " + std::move(message);
    return r;
}

PanelOpenResult openChip(const std::string& name, ChipHandle& chip) {
    chip.reset(gpiod_chip_open_lookup(name.c_str()));
    if (chip) return {};
    const int err = errno;
    if (err == EACCES || err == EPERM) {
        return failure(PanelError::NoAccess,
                       "GPIO chip \"" + name + "\": " + std::strerror(err) +
                           " (the service user needs the gpio group, see docs/HARDWARE.md)");
    }
    if (err == ENOTTY || err == ENODEV) {
        return failure(PanelError::NoChip, "\"" + name + "\" is not a GPIO chip device");
    }
    return failure(PanelError::NoChip, "GPIO chip \"" + name +
                                           "\" not found (no chip by that name, path, label "
                                           "or number; `gpiodetect` lists them)");
}

// Gets a line and checks it is free, naming whoever holds it.
PanelOpenResult findLine(gpiod_chip* chip, const std::string& chip_name, const LineSpec& spec,
                         gpiod_line*& line) {
    const auto count = gpiod_chip_num_lines(chip);
    if (spec.offset < 0 || static_cast<unsigned>(spec.offset) >= count) {
        return failure(PanelError::NoSuchLine, lineText(spec, chip_name) +
                                                   " does not exist (the chip has " +
                                                   std::to_string(count) + " lines)");
    }
    line = gpiod_chip_get_line(chip, static_cast<unsigned>(spec.offset));
    if (line == nullptr) {
        return failure(PanelError::Failed, lineText(spec, chip_name) + ": " + std::strerror(errno));
    }
    if (gpiod_line_is_used(line)) {
        const char* owner = gpiod_line_consumer(line);
        return failure(PanelError::LineBusy,
                       lineText(spec, chip_name) + " is in use by " +
                           (owner != nullptr && *owner != '\0' ? "\"" + std::string(owner) + "\""
                                                               : std::string("another program")));
    }
    return {};
}

PanelOpenResult requestFailure(const LineSpec& spec, const std::string& chip_name, int err) {
    if (err == EBUSY) {
        return failure(PanelError::LineBusy, lineText(spec, chip_name) + " is in use");
    }
    return failure(PanelError::Failed,
                   lineText(spec, chip_name) + " could not be requested: " + std::strerror(err));
}

// Requests a button line for both edges, with the bias that makes an open button read
// "released"; a chip or kernel that refuses a bias gets the line without one (then the
// board needs external pull resistors, which the note says).
PanelOpenResult requestButton(gpiod_line* line, const LineSpec& spec,
                              const std::string& chip_name, bool active_low,
                              std::string& notes) {
    const int bias = active_low ? GPIOD_LINE_REQUEST_FLAG_BIAS_PULL_UP
                                : GPIOD_LINE_REQUEST_FLAG_BIAS_PULL_DOWN;
    if (gpiod_line_request_both_edges_events_flags(line, kConsumer, bias) == 0) return {};
    const int err = errno;
    if (err == EBUSY) return requestFailure(spec, chip_name, err);
    if (gpiod_line_request_both_edges_events(line, kConsumer) != 0) {
        return requestFailure(spec, chip_name, errno);
    }
    if (!notes.empty()) notes += "; ";
    notes += lineText(spec, chip_name) + ": internal pull-" + (active_low ? "up" : "down") +
             " refused (" + std::strerror(err) + "), an external resistor is needed";
    return {};
}

PanelOpenResult watchLine(int epoll_fd, gpiod_line* line, std::size_t index,
                          const LineSpec& spec, const std::string& chip_name) {
    const int fd = gpiod_line_event_get_fd(line);
    // Non-blocking, so a spurious wake-up can never stall the daemon's loop in read().
    const int flags = fd < 0 ? -1 : fcntl(fd, F_GETFL);
    epoll_event ev{};
    ev.events = EPOLLIN;
    ev.data.u32 = static_cast<std::uint32_t>(index);
    if (flags < 0 || fcntl(fd, F_SETFL, flags | O_NONBLOCK) < 0 ||
        epoll_ctl(epoll_fd, EPOLL_CTL_ADD, fd, &ev) < 0) {
        return failure(PanelError::Failed,
                       lineText(spec, chip_name) + ": cannot poll it: " + std::strerror(errno));
    }
    return {};
}

}  // namespace

PanelOpenResult tryOpenGpioPanel(const GpioConfig& config, const ButtonTiming& timing) {
    ChipHandle chip;
    if (PanelOpenResult r = openChip(config.chip, chip); r.error != PanelError::None) return r;
    // Messages use the kernel's name (gpiochip3), plus what the config said if different.
    std::string chip_name = gpiod_chip_name(chip.get());
    if (config.chip != chip_name) chip_name += " (\"" + config.chip + "\")";

    const std::array<LineSpec, kButtonCount + 1> specs{{{"REST", config.rest_line},
                                                        {"POSE", config.pose_line},
                                                        {"RECORD", config.record_line},
                                                        {"LED", config.led_line}}};
    std::array<gpiod_line*, kButtonCount + 1> lines{};
    for (std::size_t i = 0; i < specs.size(); ++i) {
        PanelOpenResult r = findLine(chip.get(), chip_name, specs[i], lines[i]);
        if (r.error != PanelError::None) return r;
    }

    UniqueFd epoll(epoll_create1(EPOLL_CLOEXEC));
    if (epoll.get() < 0) {
        return failure(PanelError::Failed, std::string("epoll: ") + std::strerror(errno));
    }
    std::string notes;
    std::array<LineHandle, kButtonCount> buttons;
    std::array<bool, kButtonCount> levels{};
    for (std::size_t i = 0; i < kButtonCount; ++i) {
        PanelOpenResult r = requestButton(lines[i], specs[i], chip_name, config.active_low, notes);
        if (r.error != PanelError::None) return r;
        buttons[i] = LineHandle(lines[i]);
        r = watchLine(epoll.get(), lines[i], i, specs[i], chip_name);
        if (r.error != PanelError::None) return r;
        // The level now is the stable start: a button already down fires nothing yet.
        const int value = gpiod_line_get_value(lines[i]);
        levels[i] = value < 0 ? config.active_low : value != 0;
    }
    if (gpiod_line_request_output(lines[kButtonCount], kConsumer, 0) != 0) {
        return requestFailure(specs[kButtonCount], chip_name, errno);
    }
    LineHandle led(lines[kButtonCount]);

    PanelOpenResult result;
    result.message = std::move(notes);
    result.panel = std::make_unique<GpioPanel>(std::move(chip), std::move(buttons), std::move(led),
                                               std::move(epoll), timing, levels,
                                               std::move(chip_name), specs, monotonicNowNs());
    return result;
}

}  // namespace facebox
