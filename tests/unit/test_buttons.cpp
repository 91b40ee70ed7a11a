// Buttons and status LED (hal/button_logic.hpp, hal/buttons.hpp): debounce, press vs hold and
// LED patterns with simulated edges and hand-driven time, and the fake panel through its fd.
// The libgpiod backend is tested in test_gpio_panel.cpp.
#include <poll.h>

#include <algorithm>
#include <set>
#include <thread>

#include <gtest/gtest.h>

#include "hal/button_logic.hpp"
#include "hal/buttons.hpp"
#include "../support/fake_button_panel.hpp"

namespace facebox {
namespace {

constexpr std::int64_t kMs = 1'000'000;
constexpr std::int64_t kSec = 1000 * kMs;

constexpr bool kHigh = true;
constexpr bool kLow = false;

// Drives a ButtonLogic with a ticking loop, as the daemon would: a tick every `tick_ms`.
class LogicDriver {
public:
    explicit LogicDriver(const ButtonTiming& timing = {})
        : logic_(timing, {timing.active_low, timing.active_low, timing.active_low}, 0),
          timing_(timing) {}

    void edge(Button b, bool level, std::int64_t t) { logic_.edge(b, level, t, events_); }
    void press(Button b, std::int64_t t) { edge(b, !timing_.active_low, t); }
    void release(Button b, std::int64_t t) { edge(b, timing_.active_low, t); }
    // Lets time run to t, ticking on the way (every 1 ms) like a poll loop.
    void runUntil(std::int64_t t) {
        for (; now_ <= t; now_ += kMs) logic_.advance(now_, events_);
        now_ = t;
    }

    ButtonLogic logic_;
    ButtonTiming timing_;
    std::vector<ButtonEvent> events_;
    std::int64_t now_ = 0;
};

// Edges of a bouncing contact: `flips` alternations over `span`, ending at `final_level`.
void bounce(LogicDriver& d, Button b, bool final_level, std::int64_t start, int flips,
            std::int64_t span) {
    for (int i = 0; i < flips; ++i) {
        const bool level = (flips - 1 - i) % 2 == 0 ? final_level : !final_level;
        d.edge(b, level, start + span * i / flips);
    }
}

// --- debounce ----------------------------------------------------------------------------

TEST(ButtonDebouncer, BounceWithinFiveMsYieldsOneChange) {
    ButtonDebouncer deb(30 * kMs, /*active_low=*/true, kHigh);
    std::vector<LevelChange> out;
    // Contact bounce on the press: low/high flips over 4 ms, then it stays low.
    const std::int64_t edges[] = {0, 1 * kMs, 2 * kMs, 3 * kMs, 4 * kMs};
    bool level = kLow;
    for (const std::int64_t t : edges) {
        deb.edge(level, t, out);
        level = !level;
    }
    deb.advance(20 * kMs, out);
    EXPECT_TRUE(out.empty());
    deb.advance(34 * kMs, out);
    ASSERT_EQ(out.size(), 1u);
    EXPECT_TRUE(out[0].pressed);
    EXPECT_EQ(out[0].time_ns, 4 * kMs);  // the start of the stable level
    deb.advance(100 * kMs, out);
    EXPECT_EQ(out.size(), 1u);
}

TEST(ButtonDebouncer, ShorterThanDebounceIsIgnored) {
    ButtonDebouncer deb(30 * kMs, true, kHigh);
    std::vector<LevelChange> out;
    deb.edge(kLow, 10 * kMs, out);
    EXPECT_EQ(deb.deadlineNs(), 40 * kMs);
    deb.edge(kHigh, 35 * kMs, out);  // back before 30 ms had passed
    EXPECT_EQ(deb.deadlineNs(), kNoDeadline);
    deb.advance(1 * kSec, out);
    EXPECT_TRUE(out.empty());
    EXPECT_FALSE(deb.pressed());
}

TEST(ButtonDebouncer, LateLoopConfirmsPendingLevelAtItsOwnTime) {
    // The loop never ticked between press and release: the press still counts.
    ButtonDebouncer deb(30 * kMs, true, kHigh);
    std::vector<LevelChange> out;
    deb.edge(kLow, 0, out);
    deb.edge(kHigh, 200 * kMs, out);
    ASSERT_EQ(out.size(), 1u);
    EXPECT_TRUE(out[0].pressed);
    deb.advance(230 * kMs, out);
    ASSERT_EQ(out.size(), 2u);
    EXPECT_FALSE(out[1].pressed);
    EXPECT_EQ(out[1].time_ns, 200 * kMs);
}

TEST(ButtonDebouncer, ZeroDebounceConfirmsAtOnce) {
    ButtonDebouncer deb(0, true, kHigh);
    std::vector<LevelChange> out;
    deb.edge(kLow, 5 * kMs, out);
    ASSERT_EQ(out.size(), 1u);
    EXPECT_TRUE(out[0].pressed);
}

TEST(ButtonDebouncer, RepeatedLevelAndOldTimestampsAreHarmless) {
    ButtonDebouncer deb(30 * kMs, true, kHigh);
    std::vector<LevelChange> out;
    deb.edge(kLow, 100 * kMs, out);
    deb.edge(kLow, 110 * kMs, out);  // a resync sample with the same level: no restart
    EXPECT_EQ(deb.deadlineNs(), 130 * kMs);
    deb.edge(kLow, 50 * kMs, out);  // older than what was seen: clamped, still no restart
    EXPECT_EQ(deb.deadlineNs(), 130 * kMs);
}

TEST(ButtonDebouncer, ActiveHighInvertsTheSense) {
    ButtonDebouncer deb(10 * kMs, /*active_low=*/false, kLow);
    std::vector<LevelChange> out;
    deb.edge(kHigh, 0, out);
    deb.advance(10 * kMs, out);
    ASSERT_EQ(out.size(), 1u);
    EXPECT_TRUE(out[0].pressed);
    EXPECT_TRUE(deb.pressed());
}

// --- press vs hold -----------------------------------------------------------------------

TEST(ButtonLogic, BouncyPressAndReleaseYieldOnePress) {
    LogicDriver d;
    bounce(d, Button::Pose, kLow, 100 * kMs, 6, 5 * kMs);
    d.runUntil(300 * kMs);
    EXPECT_TRUE(d.events_.empty());  // hold-capable button: Press waits for the release
    bounce(d, Button::Pose, kHigh, 400 * kMs, 5, 4 * kMs);
    d.runUntil(600 * kMs);
    ASSERT_EQ(d.events_.size(), 1u);
    EXPECT_EQ(d.events_[0].button, Button::Pose);
    EXPECT_EQ(d.events_[0].action, ButtonAction::Press);
}

TEST(ButtonLogic, PressShorterThanDebounceIsIgnored) {
    LogicDriver d;
    d.press(Button::Pose, 100 * kMs);
    d.release(Button::Pose, 120 * kMs);  // 20 ms < 30 ms debounce
    d.runUntil(1 * kSec);
    d.press(Button::Record, 1100 * kMs);
    d.release(Button::Record, 1101 * kMs);
    d.runUntil(2 * kSec);
    EXPECT_TRUE(d.events_.empty());
}

TEST(ButtonLogic, PoseHoldTwoSecondsFiresOneHoldNoPress) {
    LogicDriver d;
    d.press(Button::Pose, 100 * kMs);
    d.runUntil(2099 * kMs);
    EXPECT_TRUE(d.events_.empty());
    d.runUntil(2100 * kMs);
    ASSERT_EQ(d.events_.size(), 1u);
    EXPECT_EQ(d.events_[0].action, ButtonAction::Hold);
    EXPECT_EQ(d.events_[0].button, Button::Pose);
    EXPECT_EQ(d.events_[0].time_ns, 2100 * kMs);
    // Still held for a while, then a bouncy release: nothing more.
    d.runUntil(5 * kSec);
    bounce(d, Button::Pose, kHigh, 5 * kSec, 4, 3 * kMs);
    d.runUntil(6 * kSec);
    EXPECT_EQ(d.events_.size(), 1u);
}

TEST(ButtonLogic, PoseShortPressIsPressAtRelease) {
    LogicDriver d;
    d.press(Button::Pose, 0);
    d.release(Button::Pose, 1500 * kMs);
    d.runUntil(3 * kSec);
    ASSERT_EQ(d.events_.size(), 1u);
    EXPECT_EQ(d.events_[0].action, ButtonAction::Press);
    EXPECT_EQ(d.events_[0].time_ns, 1500 * kMs);
}

TEST(ButtonLogic, RestHoldsThreeSeconds) {
    LogicDriver d;
    d.press(Button::Rest, 0);
    d.release(Button::Rest, 2500 * kMs);  // past POSE's 2 s, short of REST's 3 s
    d.runUntil(2600 * kMs);
    ASSERT_EQ(d.events_.size(), 1u);
    EXPECT_EQ(d.events_[0].action, ButtonAction::Press);

    d.press(Button::Rest, 4 * kSec);
    d.runUntil(6999 * kMs);
    EXPECT_EQ(d.events_.size(), 1u);
    d.runUntil(7 * kSec);
    ASSERT_EQ(d.events_.size(), 2u);
    EXPECT_EQ(d.events_[1].action, ButtonAction::Hold);
    EXPECT_EQ(d.events_[1].button, Button::Rest);
    d.release(Button::Rest, 8 * kSec);
    d.runUntil(9 * kSec);
    EXPECT_EQ(d.events_.size(), 2u);
}

TEST(ButtonLogic, RecordIsPressOnlyAndFiresOnThePress) {
    LogicDriver d;
    d.press(Button::Record, 100 * kMs);
    d.runUntil(129 * kMs);
    EXPECT_TRUE(d.events_.empty());
    d.runUntil(130 * kMs);  // debounced
    ASSERT_EQ(d.events_.size(), 1u);
    EXPECT_EQ(d.events_[0].action, ButtonAction::Press);
    EXPECT_EQ(d.events_[0].time_ns, 100 * kMs);
    d.runUntil(10 * kSec);  // held long: no hold for RECORD
    d.release(Button::Record, 10 * kSec);
    d.runUntil(11 * kSec);
    EXPECT_EQ(d.events_.size(), 1u);
}

TEST(ButtonLogic, HoldThresholdsAreParameters) {
    ButtonTiming t;
    t.pose_hold_ns = 500 * kMs;
    t.record_hold_ns = 1 * kSec;
    LogicDriver d(t);
    d.press(Button::Pose, 0);
    d.press(Button::Record, 0);
    d.runUntil(2 * kSec);
    ASSERT_EQ(d.events_.size(), 2u);
    EXPECT_EQ(d.events_[0].button, Button::Pose);
    EXPECT_EQ(d.events_[0].time_ns, 500 * kMs);
    EXPECT_EQ(d.events_[1].button, Button::Record);
    EXPECT_EQ(d.events_[1].action, ButtonAction::Hold);
}

TEST(ButtonLogic, ReleaseJustBeforeHoldIsAPressEvenIfDebouncedAfter) {
    // Released at 1.99 s; the release is only confirmed at 2.02 s, after the hold time.
    LogicDriver d;
    d.press(Button::Pose, 0);
    d.runUntil(1990 * kMs);
    d.release(Button::Pose, 1990 * kMs);
    d.runUntil(3 * kSec);
    ASSERT_EQ(d.events_.size(), 1u);
    EXPECT_EQ(d.events_[0].action, ButtonAction::Press);
}

TEST(ButtonLogic, GlitchDuringHoldDoesNotBreakIt) {
    LogicDriver d;
    d.press(Button::Pose, 0);
    d.runUntil(1995 * kMs);
    d.release(Button::Pose, 1995 * kMs);  // a 10 ms dropout across the hold time
    d.press(Button::Pose, 2005 * kMs);
    d.runUntil(3 * kSec);
    ASSERT_EQ(d.events_.size(), 1u);
    EXPECT_EQ(d.events_[0].action, ButtonAction::Hold);
    EXPECT_EQ(d.events_[0].time_ns, 2000 * kMs);
}

TEST(ButtonLogic, LateReleaseAfterHoldTimeIsStillAHold) {
    // The loop was busy: no tick between the press and a release 2.5 s later.
    ButtonTiming t;
    ButtonLogic logic(t, {kHigh, kHigh, kHigh}, 0);
    std::vector<ButtonEvent> out;
    logic.edge(Button::Pose, kLow, 0, out);
    logic.edge(Button::Pose, kHigh, 2500 * kMs, out);
    logic.advance(3 * kSec, out);
    ASSERT_EQ(out.size(), 1u);
    EXPECT_EQ(out[0].action, ButtonAction::Hold);
    EXPECT_EQ(out[0].time_ns, 2 * kSec);
}

TEST(PressHoldDetector, LateReleaseOnItsOwnIsAHold) {
    PressHoldDetector det(Button::Pose, 2 * kSec);
    std::vector<ButtonEvent> out;
    det.change({true, 0}, out);
    det.change({false, 2500 * kMs}, out);  // no advance() in between
    ASSERT_EQ(out.size(), 1u);
    EXPECT_EQ(out[0].action, ButtonAction::Hold);
    EXPECT_EQ(det.deadlineNs(), kNoDeadline);
}

TEST(ButtonLogic, ActiveHighPanel) {
    ButtonTiming t;
    t.active_low = false;
    LogicDriver d(t);
    d.edge(Button::Pose, kHigh, 0);
    d.edge(Button::Pose, kLow, 300 * kMs);
    d.runUntil(1 * kSec);
    ASSERT_EQ(d.events_.size(), 1u);
    EXPECT_EQ(d.events_[0].action, ButtonAction::Press);
    // The same physical levels on an active-low panel are a release then a press: nothing yet.
    LogicDriver low;
    low.edge(Button::Pose, kHigh, 0);
    low.edge(Button::Pose, kLow, 300 * kMs);
    low.runUntil(1 * kSec);
    EXPECT_TRUE(low.events_.empty());
    EXPECT_TRUE(low.logic_.down(Button::Pose));
}

TEST(ButtonLogic, OverlappingPressesOnTwoButtons) {
    LogicDriver d;
    d.press(Button::Rest, 0);
    d.press(Button::Pose, 100 * kMs);
    d.runUntil(400 * kMs);
    d.release(Button::Rest, 400 * kMs);
    d.runUntil(2200 * kMs);
    d.release(Button::Pose, 2200 * kMs);
    d.runUntil(4 * kSec);
    ASSERT_EQ(d.events_.size(), 2u);
    EXPECT_EQ(d.events_[0].button, Button::Rest);
    EXPECT_EQ(d.events_[0].action, ButtonAction::Press);
    EXPECT_EQ(d.events_[1].button, Button::Pose);
    EXPECT_EQ(d.events_[1].action, ButtonAction::Hold);
    EXPECT_EQ(d.events_[1].time_ns, 2100 * kMs);
}

TEST(ButtonLogic, EventsOfOneCallComeInTimeOrder) {
    ButtonLogic logic(ButtonTiming{}, {kHigh, kHigh, kHigh}, 0);
    std::vector<ButtonEvent> out;
    logic.edge(Button::Rest, kLow, 0, out);          // REST hold due at 3.0 s
    logic.edge(Button::Pose, kLow, 500 * kMs, out);  // POSE hold due at 2.5 s
    logic.advance(4 * kSec, out);
    ASSERT_EQ(out.size(), 2u);
    EXPECT_EQ(out[0].button, Button::Pose);
    EXPECT_EQ(out[1].button, Button::Rest);
}

TEST(ButtonLogic, ButtonDownAtStartFiresNothingUntilPressedAgain) {
    ButtonLogic logic(ButtonTiming{}, {kLow, kHigh, kHigh}, 0);  // REST held at boot
    std::vector<ButtonEvent> out;
    logic.advance(5 * kSec, out);
    logic.edge(Button::Rest, kHigh, 5 * kSec, out);
    logic.advance(6 * kSec, out);
    EXPECT_TRUE(out.empty());
    logic.edge(Button::Rest, kLow, 7 * kSec, out);
    logic.edge(Button::Rest, kHigh, 7200 * kMs, out);
    logic.advance(8 * kSec, out);
    ASSERT_EQ(out.size(), 1u);
    EXPECT_EQ(out[0].action, ButtonAction::Press);
}

TEST(ButtonLogic, DeadlinesTellTheLoopWhenToWake) {
    ButtonLogic logic(ButtonTiming{}, {kHigh, kHigh, kHigh}, 0);
    std::vector<ButtonEvent> out;
    EXPECT_EQ(logic.nextDeadlineNs(), kNoDeadline);
    logic.edge(Button::Pose, kLow, 100 * kMs, out);
    EXPECT_EQ(logic.nextDeadlineNs(), 130 * kMs);  // debounce
    logic.advance(130 * kMs, out);
    EXPECT_EQ(logic.nextDeadlineNs(), 2100 * kMs);  // hold
    logic.advance(2100 * kMs, out);
    EXPECT_EQ(logic.nextDeadlineNs(), kNoDeadline);
    logic.edge(Button::Pose, kHigh, 3 * kSec, out);
    EXPECT_EQ(logic.nextDeadlineNs(), 3030 * kMs);
}

TEST(ButtonLogic, DeadlineNeverLiesInThePast) {
    // A release being debounced across the hold time: the hold is on hold, and the loop must
    // be woken when the debounce ends, not at the (already passed) hold time, or it spins.
    ButtonLogic logic(ButtonTiming{}, {kHigh, kHigh, kHigh}, 0);
    std::vector<ButtonEvent> out;
    logic.edge(Button::Pose, kLow, 0, out);
    logic.advance(1990 * kMs, out);
    logic.edge(Button::Pose, kHigh, 1990 * kMs, out);
    for (std::int64_t now = 1990 * kMs; now <= 2100 * kMs; now += kMs) {
        logic.advance(now, out);
        EXPECT_GT(logic.nextDeadlineNs(), now);
    }
    ASSERT_EQ(out.size(), 1u);
    EXPECT_EQ(out[0].action, ButtonAction::Press);
}

TEST(ButtonLogic, ResetDropsAHalfSeenPress) {
    ButtonLogic logic(ButtonTiming{}, {kHigh, kHigh, kHigh}, 0);
    std::vector<ButtonEvent> out;
    logic.edge(Button::Pose, kLow, 0, out);
    logic.advance(100 * kMs, out);
    logic.reset(Button::Pose, kHigh, 200 * kMs);  // line lost while down
    logic.advance(5 * kSec, out);
    EXPECT_TRUE(out.empty());
    EXPECT_EQ(logic.nextDeadlineNs(), kNoDeadline);
}

// --- the fake panel through its fd --------------------------------------------------------

bool readable(int fd) {
    pollfd p{fd, POLLIN, 0};
    return poll(&p, 1, 0) == 1 && (p.revents & POLLIN) != 0;
}

TEST(FakeButtonPanel, FdTurnsReadableOnInjectionAndDrains) {
    FakeButtonPanel panel;
    ASSERT_GE(panel.fd(), 0);
    EXPECT_FALSE(readable(panel.fd()));
    std::thread injector([&] {
        panel.injectPress(Button::Pose, 0);
        panel.injectRelease(Button::Pose, 200 * kMs);
    });
    injector.join();
    EXPECT_TRUE(readable(panel.fd()));
    std::vector<ButtonEvent> out;
    panel.onReadable(210 * kMs, out);
    EXPECT_FALSE(readable(panel.fd()));
    EXPECT_TRUE(out.empty());  // the release is still being debounced
    EXPECT_EQ(panel.nextDeadlineNs(), 230 * kMs);
    panel.onTick(230 * kMs, out);
    ASSERT_EQ(out.size(), 1u);
    EXPECT_EQ(out[0].button, Button::Pose);
    EXPECT_EQ(out[0].action, ButtonAction::Press);
}

TEST(FakeButtonPanel, LedWritesOnlyOnChange) {
    FakeButtonPanel panel;
    panel.setLed(true);
    panel.setLed(true);
    panel.setLed(false);
    EXPECT_FALSE(panel.led());
    EXPECT_EQ(panel.ledWrites(), 2);
}

// --- LED patterns -------------------------------------------------------------------------

// Levels sampled every ms over [from, from + span).
std::vector<bool> sample(const LedPattern& led, std::int64_t from, std::int64_t span) {
    std::vector<bool> v;
    for (std::int64_t t = from; t < from + span; t += kMs) v.push_back(led.levelAt(t));
    return v;
}

// Number of separate "on" runs, and the longest "off" run in samples (ms), over one cycle.
void runs(const std::vector<bool>& v, int& on_runs, int& longest_off) {
    on_runs = 0;
    longest_off = 0;
    int off = 0;
    for (std::size_t i = 0; i < v.size(); ++i) {
        if (v[i] && (i == 0 || !v[i - 1])) ++on_runs;
        off = v[i] ? 0 : off + 1;
        longest_off = std::max(longest_off, off);
    }
}

TEST(LedPattern, CalibratingStepIsTheBlinkCountPerCycle) {
    for (int step = 1; step <= 5; ++step) {
        const LedPattern led(LedState::Calibrating, step, 7 * kSec);
        const std::int64_t cycle = led.cycleNs();
        EXPECT_EQ(cycle, (step * 500 + 1200) * kMs);
        int on_runs = 0;
        int longest_off = 0;
        runs(sample(led, 7 * kSec, cycle), on_runs, longest_off);
        EXPECT_EQ(on_runs, step) << "step " << step;
        EXPECT_EQ(longest_off, 1500) << "step " << step;  // the pause
        // The next cycle repeats it exactly.
        EXPECT_EQ(sample(led, 7 * kSec, cycle), sample(led, 7 * kSec + cycle, cycle));
    }
}

TEST(LedPattern, BlinkRates) {
    int on_runs = 0;
    int longest_off = 0;
    runs(sample(LedPattern(LedState::NoCamera), 0, 10 * kSec), on_runs, longest_off);
    EXPECT_EQ(on_runs, 5);  // 0.5 Hz
    runs(sample(LedPattern(LedState::Searching), 0, 10 * kSec), on_runs, longest_off);
    EXPECT_EQ(on_runs, 40);  // 4 Hz
    const auto tracking = sample(LedPattern(LedState::Tracking), 0, 10 * kSec);
    EXPECT_TRUE(std::all_of(tracking.begin(), tracking.end(), [](bool b) { return b; }));
    // Recording: on, with one 100 ms dark blip per second.
    const auto rec = sample(LedPattern(LedState::Recording), 0, 10 * kSec);
    runs(rec, on_runs, longest_off);
    EXPECT_EQ(on_runs, 10);
    EXPECT_EQ(longest_off, 100);
    EXPECT_EQ(std::count(rec.begin(), rec.end(), true), 9000);
}

TEST(LedPattern, EveryStateLooksDifferent) {
    std::vector<std::vector<bool>> seen;
    for (const LedState s : {LedState::NoCamera, LedState::Searching, LedState::Tracking,
                             LedState::Recording}) {
        seen.push_back(sample(LedPattern(s), 0, 6 * kSec));
    }
    for (int step = 1; step <= 8; ++step) {
        seen.push_back(sample(LedPattern(LedState::Calibrating, step), 0, 6 * kSec));
    }
    const std::set<std::vector<bool>> distinct(seen.begin(), seen.end());
    EXPECT_EQ(distinct.size(), seen.size());
}

TEST(LedPattern, NextChangeMatchesLevelAt) {
    for (const LedState s : {LedState::NoCamera, LedState::Searching, LedState::Recording,
                             LedState::Calibrating}) {
        const LedPattern led(s, 3, 123 * kMs);
        std::int64_t t = 0;
        for (int changes = 0; changes < 20; ++changes) {
            const std::int64_t next = led.nextChangeNs(t);
            ASSERT_GT(next, t);
            ASSERT_NE(next, kNoDeadline);
            EXPECT_EQ(led.levelAt(next - 1), led.levelAt(t)) << ledStateName(s);
            EXPECT_NE(led.levelAt(next), led.levelAt(t)) << ledStateName(s);
            t = next;
        }
    }
    EXPECT_EQ(LedPattern(LedState::Tracking).nextChangeNs(5 * kSec), kNoDeadline);
}

TEST(LedPattern, SetRestartsOnlyOnAChange) {
    LedPattern led(LedState::Calibrating, 2, 0);
    led.set(LedState::Calibrating, 2, 300 * kMs);  // same: keeps its phase
    EXPECT_FALSE(led.levelAt(300 * kMs));
    led.set(LedState::Calibrating, 3, 300 * kMs);  // next group: starts with a blink now
    EXPECT_TRUE(led.levelAt(300 * kMs));
    EXPECT_EQ(led.step(), 3);
    led.set(LedState::Tracking, 1, 400 * kMs);
    led.set(LedState::Tracking, 7, 500 * kMs);  // step means nothing outside calibration
    EXPECT_EQ(led.state(), LedState::Tracking);
    EXPECT_TRUE(led.levelAt(450 * kMs));
}

TEST(LedPattern, ChooseStateByPriority) {
    EXPECT_EQ(chooseLedState(false, true, true, 2), LedState::NoCamera);
    EXPECT_EQ(chooseLedState(true, true, true, 2), LedState::Calibrating);
    EXPECT_EQ(chooseLedState(true, false, true, 0), LedState::Recording);
    EXPECT_EQ(chooseLedState(true, false, false, 0), LedState::Searching);
    EXPECT_EQ(chooseLedState(true, true, false, 0), LedState::Tracking);
    // A failed take shows until the next one starts, over tracking but under the rest.
    EXPECT_EQ(chooseLedState(true, true, false, 0, true), LedState::TakeFailed);
    EXPECT_EQ(chooseLedState(true, true, true, 0, true), LedState::Recording);
    EXPECT_EQ(chooseLedState(true, true, false, 1, true), LedState::Calibrating);
    EXPECT_EQ(chooseLedState(false, true, false, 0, true), LedState::NoCamera);
}

}  // namespace
}  // namespace facebox
