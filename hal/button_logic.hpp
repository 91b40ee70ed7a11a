// Button and status-LED logic for the box (SPEC section 4), kept free of any GPIO header so it
// runs the same over libgpiod, the fake panel and the unit tests.
//
// A button line goes through two stages:
//   raw edges (physical level, timestamp) --ButtonDebouncer--> debounced press / release
//   debounced press / release --PressHoldDetector--> ButtonEvent (Press or Hold)
// ButtonLogic runs the three lines (REST, POSE, RECORD) through both stages and tells the
// caller when it next needs time to pass (debounce windows, hold timers).
//
// LedPattern turns the box state into an on/off level over time; the table is in LedPattern.
//
// All times are CLOCK_MONOTONIC nanoseconds. Nothing here reads a clock: callers pass `now`,
// so tests drive time by hand.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <string_view>
#include <vector>

namespace facebox {

// "Nothing pending": the value every deadline takes when no timer is running.
inline constexpr std::int64_t kNoDeadline = std::numeric_limits<std::int64_t>::max();

enum class Button { Rest, Pose, Record };
inline constexpr std::size_t kButtonCount = 3;

// Press: the button went down and came up before its hold time (fired on the release), or,
// for a button without a hold time (RECORD), fired as soon as the press is debounced.
// Hold: fired once when the hold time is reached while still down; its release fires nothing.
enum class ButtonAction { Press, Hold };

struct ButtonEvent {
    Button button;
    ButtonAction action;
    std::int64_t time_ns;  // when it happened (release edge, press edge, or press + hold time)
};

std::string_view buttonName(Button button);        // "REST", "POSE", "RECORD"
std::string_view actionName(ButtonAction action);  // "press", "hold"

struct ButtonTiming {
    std::int64_t debounce_ns = 30'000'000;
    bool active_low = true;  // pressed = physical low (button to GND, pull-up)
    // Hold thresholds per button; 0 or less: the button has no hold, only Press.
    std::int64_t rest_hold_ns = 3'000'000'000;  // abandon calibration
    std::int64_t pose_hold_ns = 2'000'000'000;  // redo the previous group
    std::int64_t record_hold_ns = 0;            // start / stop a take: press only

    [[nodiscard]] std::int64_t holdNs(Button button) const;
};

// A debounced transition of one button.
struct LevelChange {
    bool pressed;
    std::int64_t time_ns;  // the raw edge that began the stable period, not when it was confirmed
};

// Software debounce of one line: a level counts once it has been stable for debounce_ns;
// shorter excursions (contact bounce, glitches) are dropped. Works on levels, not edge counts,
// so a lost or duplicated kernel edge cannot flip the sense of the button.
class ButtonDebouncer {
public:
    // initial_level: the physical level at start (read from the line); it counts as stable, so
    // a button already down when the box starts fires nothing until released and pressed again.
    ButtonDebouncer(std::int64_t debounce_ns, bool active_low, bool initial_level,
                    std::int64_t start_ns = 0);

    // A raw level seen at time_ns (an edge, or a sampled value: the same level again is a
    // no-op). Appends the debounced changes confirmed up to time_ns.
    void edge(bool level, std::int64_t time_ns, std::vector<LevelChange>& out);
    // Lets time pass: confirms the pending level if it has been stable long enough.
    void advance(std::int64_t now_ns, std::vector<LevelChange>& out);
    // Forgets everything (the line was lost or re-read): `level` becomes the stable level.
    void reset(bool level, std::int64_t time_ns);

    [[nodiscard]] bool pressed() const { return toPressed(stable_level_); }
    [[nodiscard]] bool rawLevel() const { return raw_level_; }
    [[nodiscard]] bool pending() const { return raw_level_ != stable_level_; }
    // Start of the pending level (only meaningful while pending()).
    [[nodiscard]] std::int64_t pendingSinceNs() const { return raw_since_ns_; }
    // When the pending level will be confirmed; kNoDeadline if none is pending.
    [[nodiscard]] std::int64_t deadlineNs() const;

private:
    [[nodiscard]] bool toPressed(bool level) const { return level != active_low_; }

    std::int64_t debounce_ns_;
    bool active_low_;
    bool raw_level_;
    bool stable_level_;
    std::int64_t raw_since_ns_;
    std::int64_t last_ns_;  // latest time seen; earlier timestamps are clamped to it
};

// Press vs hold for one button, on debounced changes.
class PressHoldDetector {
public:
    // hold_ns <= 0: no hold; Press fires on the (debounced) press itself.
    PressHoldDetector(Button button, std::int64_t hold_ns);

    void change(const LevelChange& change, std::vector<ButtonEvent>& out);
    // Fires Hold once the button has been down for hold_ns.
    void advance(std::int64_t now_ns, std::vector<ButtonEvent>& out);
    void reset() { down_ = false; }

    [[nodiscard]] bool down() const { return down_; }
    [[nodiscard]] std::int64_t deadlineNs() const;

private:
    Button button_;
    std::int64_t hold_ns_;
    bool down_ = false;
    bool hold_fired_ = false;
    std::int64_t down_since_ns_ = 0;
};

// The three buttons of the panel, each through its debouncer and detector. Events come out in
// time order within one call.
class ButtonLogic {
public:
    // initial_levels: physical level of REST, POSE, RECORD at start_ns.
    ButtonLogic(const ButtonTiming& timing, std::array<bool, kButtonCount> initial_levels,
                std::int64_t start_ns);

    void edge(Button button, bool level, std::int64_t time_ns, std::vector<ButtonEvent>& out);
    void advance(std::int64_t now_ns, std::vector<ButtonEvent>& out);
    // The line was lost or re-read: drop any half-seen press, no events.
    void reset(Button button, bool level, std::int64_t time_ns);

    [[nodiscard]] std::int64_t nextDeadlineNs() const;
    [[nodiscard]] bool rawLevel(Button button) const;
    [[nodiscard]] bool down(Button button) const;  // debounced
    [[nodiscard]] const ButtonTiming& timing() const { return timing_; }

private:
    struct Channel {
        ButtonDebouncer debouncer;
        PressHoldDetector detector;
    };
    void advanceChannel(Channel& channel, std::int64_t now_ns, std::vector<ButtonEvent>& out);

    ButtonTiming timing_;
    std::array<Channel, kButtonCount> channels_;
};

// Stable sort of out[from..] by time (events of several buttons gathered in one call).
void orderByTime(std::vector<ButtonEvent>& out, std::size_t from);

// What the status LED shows, in priority order as chooseLedState() picks it.
enum class LedState { NoCamera, Searching, Tracking, Calibrating, Recording, TakeFailed };

std::string_view ledStateName(LedState state);

// The LED patterns (times in ms; a cycle repeats from the moment the state was set):
//   state            pattern                                   reads as
//   NoCamera         on 1000, off 1000              (0.5 Hz)   slow blink
//   Searching        on 125, off 125                (4 Hz)     fast blink
//   Tracking         on                                        steady on
//   Calibrating N    N x (on 200, off 300), then off 1200      N short blinks, pause
//   Recording        off 100, on 900                (1 Hz)     on with a short dark blip
//   TakeFailed       on 50, off 50                  (10 Hz)    frantic flicker: look at the page
// Calibrating's pause (1.5 s dark) is three times its longest gap, so the count is easy to
// read; its 200 ms flashes are far shorter than NoCamera's 1 s ones.
class LedPattern {
public:
    struct Segment {
        bool on;
        std::int64_t duration_ns;  // 0: forever (steady)
    };

    explicit LedPattern(LedState state = LedState::NoCamera, int step = 1,
                        std::int64_t start_ns = 0);

    // Changes the pattern; it restarts from its beginning at now_ns only if state or step
    // differ, so calling this every loop iteration is fine. step: calibration group, 1-based
    // (clamped to >= 1); ignored by the other states.
    void set(LedState state, int step, std::int64_t now_ns);

    [[nodiscard]] bool levelAt(std::int64_t now_ns) const;
    // When levelAt() next changes after now_ns; kNoDeadline for a steady pattern.
    [[nodiscard]] std::int64_t nextChangeNs(std::int64_t now_ns) const;

    [[nodiscard]] LedState state() const { return state_; }
    [[nodiscard]] int step() const { return step_; }
    [[nodiscard]] const std::vector<Segment>& segments() const { return segments_; }
    [[nodiscard]] std::int64_t cycleNs() const { return cycle_ns_; }

    static std::vector<Segment> patternFor(LedState state, int step);

private:
    // Offset into the cycle and the index of the segment it falls in.
    [[nodiscard]] std::size_t segmentAt(std::int64_t now_ns, std::int64_t& offset_ns) const;

    LedState state_;
    int step_;
    std::int64_t start_ns_;
    std::vector<Segment> segments_;
    std::int64_t cycle_ns_ = 0;  // 0: steady
};

// Which state the LED shows when several apply: no camera (nothing else works), then
// calibrating (the stage hand is pressing buttons and needs the step), then recording, then a
// take that failed (disk full: until the next take starts), then searching (camera up, markers
// not found) or tracking. calibration_step 0: not calibrating.
LedState chooseLedState(bool camera_ok, bool tracking, bool recording, int calibration_step,
                        bool take_failed = false);

}  // namespace facebox
