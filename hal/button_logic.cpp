// Debounce, press/hold detection and LED patterns (see button_logic.hpp). Pure logic: time
// comes in as arguments, nothing here touches a device or a clock.
#include "hal/button_logic.hpp"

#include <algorithm>

namespace facebox {

namespace {

constexpr std::int64_t kMs = 1'000'000;

}  // namespace

std::string_view buttonName(Button button) {
    switch (button) {
        case Button::Rest: return "REST";
        case Button::Pose: return "POSE";
        case Button::Record: return "RECORD";
    }
    return "?";
}

std::string_view actionName(ButtonAction action) {
    return action == ButtonAction::Press ? "press" : "hold";
}

std::int64_t ButtonTiming::holdNs(Button button) const {
    switch (button) {
        case Button::Rest: return rest_hold_ns;
        case Button::Pose: return pose_hold_ns;
        case Button::Record: return record_hold_ns;
    }
    return 0;
}

// --- ButtonDebouncer ---------------------------------------------------------------------

ButtonDebouncer::ButtonDebouncer(std::int64_t debounce_ns, bool active_low, bool initial_level,
                                 std::int64_t start_ns)
    : debounce_ns_(std::max<std::int64_t>(debounce_ns, 0)),
      active_low_(active_low),
      raw_level_(initial_level),
      stable_level_(initial_level),
      raw_since_ns_(start_ns),
      last_ns_(start_ns) {}

void ButtonDebouncer::edge(bool level, std::int64_t time_ns, std::vector<LevelChange>& out) {
    // Kernel timestamps of one line are monotonic, but a resync sample taken "now" may be
    // followed by an older queued edge; never let time run backwards.
    time_ns = std::max(time_ns, last_ns_);
    // What was pending may have been stable long enough before this edge arrived (the loop
    // was late): confirm it first, at its own time.
    advance(time_ns, out);
    if (level != raw_level_) {
        raw_level_ = level;
        raw_since_ns_ = time_ns;
    }
    advance(time_ns, out);  // debounce 0: confirmed at once
}

void ButtonDebouncer::advance(std::int64_t now_ns, std::vector<LevelChange>& out) {
    last_ns_ = std::max(last_ns_, now_ns);
    if (!pending() || last_ns_ < raw_since_ns_ + debounce_ns_) return;
    stable_level_ = raw_level_;
    out.push_back({toPressed(stable_level_), raw_since_ns_});
}

void ButtonDebouncer::reset(bool level, std::int64_t time_ns) {
    raw_level_ = level;
    stable_level_ = level;
    raw_since_ns_ = time_ns;
    last_ns_ = std::max(last_ns_, time_ns);
}

std::int64_t ButtonDebouncer::deadlineNs() const {
    return pending() ? raw_since_ns_ + debounce_ns_ : kNoDeadline;
}

// --- PressHoldDetector -------------------------------------------------------------------

PressHoldDetector::PressHoldDetector(Button button, std::int64_t hold_ns)
    : button_(button), hold_ns_(hold_ns) {}

void PressHoldDetector::change(const LevelChange& change, std::vector<ButtonEvent>& out) {
    if (change.pressed) {
        if (down_) return;
        down_ = true;
        hold_fired_ = false;
        down_since_ns_ = change.time_ns;
        if (hold_ns_ <= 0) out.push_back({button_, ButtonAction::Press, change.time_ns});
        return;
    }
    // A release of a button never seen going down (down at start-up, or reset): nothing.
    if (!down_) return;
    // The hold may have been reached before this release was processed.
    advance(change.time_ns, out);
    down_ = false;
    if (hold_ns_ > 0 && !hold_fired_) {
        out.push_back({button_, ButtonAction::Press, change.time_ns});
    }
}

void PressHoldDetector::advance(std::int64_t now_ns, std::vector<ButtonEvent>& out) {
    if (!down_ || hold_fired_ || hold_ns_ <= 0) return;
    const std::int64_t at = down_since_ns_ + hold_ns_;
    if (now_ns < at) return;
    hold_fired_ = true;
    out.push_back({button_, ButtonAction::Hold, at});
}

std::int64_t PressHoldDetector::deadlineNs() const {
    if (!down_ || hold_fired_ || hold_ns_ <= 0) return kNoDeadline;
    return down_since_ns_ + hold_ns_;
}

// --- ButtonLogic -------------------------------------------------------------------------

ButtonLogic::ButtonLogic(const ButtonTiming& timing,
                         std::array<bool, kButtonCount> initial_levels, std::int64_t start_ns)
    : timing_(timing),
      channels_{
          Channel{ButtonDebouncer(timing.debounce_ns, timing.active_low, initial_levels[0],
                                  start_ns),
                  PressHoldDetector(Button::Rest, timing.rest_hold_ns)},
          Channel{ButtonDebouncer(timing.debounce_ns, timing.active_low, initial_levels[1],
                                  start_ns),
                  PressHoldDetector(Button::Pose, timing.pose_hold_ns)},
          Channel{ButtonDebouncer(timing.debounce_ns, timing.active_low, initial_levels[2],
                                  start_ns),
                  PressHoldDetector(Button::Record, timing.record_hold_ns)},
      } {}

void ButtonLogic::edge(Button button, bool level, std::int64_t time_ns,
                       std::vector<ButtonEvent>& out) {
    Channel& c = channels_[static_cast<std::size_t>(button)];
    // Hold timers must see time up to this edge before the edge can change the level.
    advanceChannel(c, time_ns, out);
    std::vector<LevelChange> changes;
    c.debouncer.edge(level, time_ns, changes);
    for (const LevelChange& change : changes) c.detector.change(change, out);
    advanceChannel(c, time_ns, out);
}

void ButtonLogic::advance(std::int64_t now_ns, std::vector<ButtonEvent>& out) {
    const std::size_t from = out.size();
    for (Channel& c : channels_) advanceChannel(c, now_ns, out);
    orderByTime(out, from);
}

void ButtonLogic::advanceChannel(Channel& c, std::int64_t now_ns, std::vector<ButtonEvent>& out) {
    std::vector<LevelChange> changes;
    c.debouncer.advance(now_ns, changes);
    for (const LevelChange& change : changes) c.detector.change(change, out);
    // While a release is still being debounced, the button may already be up: a hold must
    // not fire past the start of that release until the debouncer has decided (if it was a
    // bounce, the hold fires then, late by at most the debounce time).
    std::int64_t horizon = now_ns;
    if (c.debouncer.pending() && c.detector.down()) {
        horizon = std::min(horizon, c.debouncer.pendingSinceNs());
    }
    c.detector.advance(horizon, out);
}

void ButtonLogic::reset(Button button, bool level, std::int64_t time_ns) {
    Channel& c = channels_[static_cast<std::size_t>(button)];
    c.debouncer.reset(level, time_ns);
    c.detector.reset();
}

std::int64_t ButtonLogic::nextDeadlineNs() const {
    std::int64_t next = kNoDeadline;
    for (const Channel& c : channels_) {
        // A pending level is decided first; the hold timer is looked at again after that.
        const std::int64_t d =
            c.debouncer.pending() ? c.debouncer.deadlineNs() : c.detector.deadlineNs();
        next = std::min(next, d);
    }
    return next;
}

bool ButtonLogic::rawLevel(Button button) const {
    return channels_[static_cast<std::size_t>(button)].debouncer.rawLevel();
}

bool ButtonLogic::down(Button button) const {
    return channels_[static_cast<std::size_t>(button)].debouncer.pressed();
}

void orderByTime(std::vector<ButtonEvent>& out, std::size_t from) {
    if (from >= out.size()) return;
    std::stable_sort(
        out.begin() + static_cast<std::ptrdiff_t>(from), out.end(),
        [](const ButtonEvent& a, const ButtonEvent& b) { return a.time_ns < b.time_ns; });
}

// --- LedPattern --------------------------------------------------------------------------

std::string_view ledStateName(LedState state) {
    switch (state) {
        case LedState::NoCamera: return "no camera";
        case LedState::Searching: return "searching";
        case LedState::Tracking: return "tracking";
        case LedState::Calibrating: return "calibrating";
        case LedState::Recording: return "recording";
        case LedState::TakeFailed: return "take failed";
    }
    return "?";
}

std::vector<LedPattern::Segment> LedPattern::patternFor(LedState state, int step) {
    switch (state) {
        case LedState::NoCamera: return {{true, 1000 * kMs}, {false, 1000 * kMs}};
        case LedState::Searching: return {{true, 125 * kMs}, {false, 125 * kMs}};
        case LedState::Tracking: return {{true, 0}};
        case LedState::Recording: return {{false, 100 * kMs}, {true, 900 * kMs}};
        case LedState::TakeFailed: return {{true, 50 * kMs}, {false, 50 * kMs}};
        case LedState::Calibrating: {
            std::vector<Segment> s;
            for (int i = 0; i < std::max(step, 1); ++i) {
                s.push_back({true, 200 * kMs});
                s.push_back({false, 300 * kMs});
            }
            s.back().duration_ns += 1200 * kMs;  // the pause that separates the counts
            return s;
        }
    }
    return {{false, 0}};
}

LedPattern::LedPattern(LedState state, int step, std::int64_t start_ns)
    : state_(state), step_(std::max(step, 1)), start_ns_(start_ns) {
    segments_ = patternFor(state_, step_);
    for (const Segment& s : segments_) cycle_ns_ += s.duration_ns;
}

void LedPattern::set(LedState state, int step, std::int64_t now_ns) {
    step = std::max(step, 1);
    // Only the calibrating pattern depends on the step.
    const bool same_step = state != LedState::Calibrating || step == step_;
    if (state == state_ && same_step) return;
    *this = LedPattern(state, step, now_ns);
}

std::size_t LedPattern::segmentAt(std::int64_t now_ns, std::int64_t& offset_ns) const {
    std::int64_t phase = (now_ns - start_ns_) % cycle_ns_;
    if (phase < 0) phase += cycle_ns_;  // before the start: the cycle extended backwards
    std::size_t i = 0;
    while (phase >= segments_[i].duration_ns) {
        phase -= segments_[i].duration_ns;
        ++i;
    }
    offset_ns = phase;
    return i;
}

bool LedPattern::levelAt(std::int64_t now_ns) const {
    if (cycle_ns_ == 0) return segments_.front().on;
    std::int64_t offset = 0;
    return segments_[segmentAt(now_ns, offset)].on;
}

std::int64_t LedPattern::nextChangeNs(std::int64_t now_ns) const {
    if (cycle_ns_ == 0) return kNoDeadline;
    std::int64_t offset = 0;
    std::size_t i = segmentAt(now_ns, offset);
    const bool level = segments_[i].on;
    std::int64_t t = now_ns - offset;  // start of the current segment
    // Neighbouring segments may share a level (never in the table, but cheap to handle).
    for (std::size_t n = 0; n < segments_.size(); ++n) {
        t += segments_[i].duration_ns;
        i = (i + 1) % segments_.size();
        if (segments_[i].on != level) return t;
    }
    return kNoDeadline;
}

LedState chooseLedState(bool camera_ok, bool tracking, bool recording, int calibration_step,
                        bool take_failed) {
    if (!camera_ok) return LedState::NoCamera;
    if (calibration_step > 0) return LedState::Calibrating;
    if (recording) return LedState::Recording;
    if (take_failed) return LedState::TakeFailed;
    return tracking ? LedState::Tracking : LedState::Searching;
}

}  // namespace facebox
