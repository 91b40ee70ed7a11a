// SynthSession: the timeline (calibration segment, then a performance), its ground truth and
// the rendering of its frames (see session.hpp).
//
// The whole timeline's weights and marker positions are computed at construction (a few
// thousand floats per second of session), so truth() is random access and costs nothing, and
// the demo camera can loop without recomputing anything.
#include "hal/synth/session.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "hal/synth/face_model.hpp"
#include "hal/synth/random.hpp"
#include "hal/synth/render.hpp"
#include "pipeline/error.hpp"

namespace facebox {
namespace {

constexpr double kTwoPi = 6.283185307179586;
// Hold ranges written out skip the first frames of each hold (a smoother still settling on
// the tracked positions) and the last one.
constexpr int kSettleFrames = 2;
constexpr double kFadeSeconds = 1.0;  // performance fades in from and out to the rest pose

double smoothstep(double t) {
    t = std::clamp(t, 0.0, 1.0);
    return t * t * (3.0 - 2.0 * t);
}

void validate(const Layout& layout, const SynthOptions& o) {
    if (o.width < 2 || o.width % 2 != 0 || o.height < 2) {
        throw Error("synthetic camera: frame size " + std::to_string(o.width) + "x" +
                    std::to_string(o.height) + " must be at least 2x2 with an even width (YUYV)");
    }
    if (!(o.fps > 0.0) || !std::isfinite(o.fps)) throw Error("synthetic camera: fps must be > 0");
    if (!(o.noise_sigma >= 0.0) || o.noise_sigma > 64.0) {
        throw Error("synthetic camera: noise sigma must be between 0 and 64");
    }
    if (!(o.shake_px >= 0.0) || !(o.dot_radius_px > 0.0)) {
        throw Error("synthetic camera: shake must be >= 0 and the dot radius > 0");
    }
    if (o.rest_frames < 1 || o.ramp_frames < 0 || o.hold_frames < 1 || o.performance_frames < 0) {
        throw Error("synthetic camera: rest and hold need at least 1 frame, ramps and "
                    "performance at least 0");
    }
    if (layout.markers.empty()) throw Error("synthetic camera: the layout has no markers");
}


// A smooth band-limited signal: the sum of a few sinusoids with random rates and phases.
struct Wobble {
    double amp[3], freq[3], phase[3];
    Wobble(synth::Rng& rng, double f_lo, double f_hi, double amplitude) {
        for (int k = 0; k < 3; ++k) {
            amp[k] = amplitude * rng.uniform(0.6, 1.0);
            freq[k] = rng.uniform(f_lo, f_hi);
            phase[k] = rng.uniform(0.0, kTwoPi);
        }
    }
    [[nodiscard]] double at(double t) const {
        double v = 0.0;
        for (int k = 0; k < 3; ++k) v += amp[k] * std::sin(kTwoPi * freq[k] * t + phase[k]);
        return v;
    }
};

// Indices of opposing pairs present in the layout: a jaw or mouth cannot go both ways.
std::vector<std::pair<int, int>> opposingPairs(const Layout& layout) {
    std::vector<std::pair<int, int>> pairs;
    const char* names[][2] = {{"jawLeft", "jawRight"}, {"mouthLeft", "mouthRight"}};
    for (const auto& n : names) {
        const int a = layout.blendshapeIndex(n[0]);
        const int b = layout.blendshapeIndex(n[1]);
        if (a >= 0 && b >= 0) pairs.emplace_back(a, b);
    }
    return pairs;
}

// Speech: utterances of 1.5-4 s with pauses, syllables at ~3 Hz; returns the jaw weight.
class Speech {
public:
    Speech(synth::Rng& rng, double duration) {
        double t = rng.uniform(0.3, 1.0);
        while (t < duration) {
            const double len = rng.uniform(1.5, 4.0);
            bursts_.push_back({t, t + len});
            t += len + rng.uniform(0.4, 1.8);
        }
        fm_phase_ = rng.uniform(0.0, kTwoPi);
        am_phase_ = rng.uniform(0.0, kTwoPi);
    }
    [[nodiscard]] double at(double t) const {
        double envelope = 0.0;
        for (const auto& [a, b] : bursts_) {
            if (t > a && t < b) envelope = smoothstep((t - a) / 0.15) * smoothstep((b - t) / 0.15);
        }
        if (envelope == 0.0) return 0.0;
        // Syllable rate 3 +- 0.3 Hz, drifting slowly; louder and softer stretches.
        const double phase = kTwoPi * 3.0 * t + 3.0 * std::sin(kTwoPi * 0.1 * t + fm_phase_);
        const double loud = 0.75 + 0.25 * std::sin(kTwoPi * 0.6 * t + am_phase_);
        return envelope * loud * (0.15 + 0.25 * (0.5 + 0.5 * std::sin(phase)));
    }

private:
    std::vector<std::pair<double, double>> bursts_;
    double fm_phase_ = 0.0;
    double am_phase_ = 0.0;
};

// Occasional strong expressions: a group (or one of its blendshapes) rises to 0.55..1 and
// back over 0.6-1.6 s.
struct Event {
    double centre, half, strength;
    int group;
    int only;  // a single blendshape of the group, or -1 for all
    [[nodiscard]] double at(double t) const {
        const double u = (t - centre) / half;
        return std::abs(u) >= 1.0 ? 0.0 : strength * 0.5 * (1.0 + std::cos(3.141592653589793 * u));
    }
};

std::vector<Event> drawEvents(synth::Rng& rng, const Layout& layout, double duration) {
    std::vector<Event> events;
    if (layout.groups.empty()) return events;
    double t = rng.uniform(1.0, 3.0);
    while (t < duration - 0.5) {
        Event e{t, rng.uniform(0.3, 0.8), rng.uniform(0.55, 1.0),
                static_cast<int>(rng.next() % layout.groups.size()), -1};
        if (rng.uniform() < 0.35) {
            std::vector<int> members;
            for (std::size_t j = 0; j < layout.blendshapes.size(); ++j) {
                if (layout.blendshapes[j].group == e.group) members.push_back(static_cast<int>(j));
            }
            if (!members.empty()) e.only = members[rng.next() % members.size()];
        }
        events.push_back(e);
        t += rng.uniform(1.5, 4.0);
    }
    return events;
}

}  // namespace

struct SynthSession::Impl {
    SynthOptions options;
    SynthSchedule schedule;
    Layout layout;
    synth::FaceModel model;
    synth::Renderer renderer;
    std::vector<float> weights;  // frame-major, blendshapes per frame
    std::vector<Vec2> markers;   // frame-major, markers per frame
    synth::EyeTimeline eyes;     // per frame

    Impl(const Layout& l, const SynthOptions& o);
    void buildSchedule();
    void calibrationWeights();
    void calibrationEyes();
    void performanceWeights();
    void markerTruth();
    [[nodiscard]] Vec2 shake(int frame, Vec2 p, const double* phases) const;
};

namespace {

int eyeStepsOf(const Layout& layout, const SynthOptions& o) {
    return o.eye_calibration && !layout.eyes.empty() ? 7 : 0;
}

std::vector<MarkerColor> colorsOf(const Layout& layout) {
    std::vector<MarkerColor> colors;
    for (const MarkerDef& m : layout.markers) colors.push_back(m.color);
    return colors;
}

synth::RenderOptions renderOptions(const SynthOptions& o) {
    synth::RenderOptions r;
    r.width = o.width;
    r.height = o.height;
    r.seed = o.seed;
    r.noise_sigma = o.noise_sigma;
    r.dot_radius = o.dot_radius_px * static_cast<double>(o.width) / 1280.0;
    r.eye_highlight = o.eye_highlight;
    return r;
}

const Layout& validated(const Layout& layout, const SynthOptions& o) {
    validate(layout, o);
    return layout;
}

}  // namespace

SynthSession::Impl::Impl(const Layout& l, const SynthOptions& o)
    : options(o),
      layout(validated(l, o)),
      model(l, o.width, o.height, o.seed),
      renderer(renderOptions(o), colorsOf(l)) {
    buildSchedule();
    weights.assign(static_cast<std::size_t>(schedule.total_frames) * layout.blendshapes.size(), 0.0F);
    calibrationWeights();
    performanceWeights();
    markerTruth();
    // Its own random stream: the weights and markers do not change with the eyes.
    if (options.eye_motion) {
        eyes = synth::generateEyeMotion(schedule.total_frames, options.fps, options.seed);
    } else {
        eyes.frames.assign(static_cast<std::size_t>(schedule.total_frames), synth::EyePair{});
    }
    calibrationEyes();
}

// The rest hold looks ahead (blinks stay: actors blink); each eye step blends from the
// generated eyes (without their blinks) to its target and back, and holds the target.
void SynthSession::Impl::calibrationEyes() {
    if (options.eye_motion) {
        for (int f = 0; f < options.rest_frames && f < schedule.total_frames; ++f) {
            for (synth::EyeState& e : eyes.frames[static_cast<std::size_t>(f)].eye) {
                e.yaw = e.pitch = e.squint = e.wide = 0.0F;
            }
        }
    }
    if (schedule.eye_steps.empty()) return;
    const int r = options.ramp_frames;
    const int h = options.hold_frames;
    const int first = options.rest_frames + static_cast<int>(layout.groups.size()) * (2 * r + h);
    const int end = first + static_cast<int>(schedule.eye_steps.size()) * (2 * r + h);
    for (std::size_t k = 0; k < schedule.eye_steps.size(); ++k) {
        const synth::EyeState target =
            synth::eyeStepTarget(static_cast<int>(k), options.look_side_deg, options.look_up_deg,
                                 options.look_down_deg);
        const int start = first + static_cast<int>(k) * (2 * r + h);
        for (int i = 0; i < 2 * r + h; ++i) {
            double w = 1.0;
            if (i < r) w = smoothstep(static_cast<double>(i + 1) / (r + 1));
            if (i >= r + h) w = smoothstep(1.0 - static_cast<double>(i - r - h + 1) / (r + 1));
            const auto a = static_cast<float>(w);
            for (synth::EyeState& e : eyes.frames[static_cast<std::size_t>(start + i)].eye) {
                e.yaw += a * (target.yaw - e.yaw);
                e.pitch += a * (target.pitch - e.pitch);
                e.blink = a * target.blink;  // the generated blinks are left out here
                e.squint += a * (target.squint - e.squint);
                e.wide += a * (target.wide - e.wide);
            }
        }
    }
    std::erase_if(eyes.blinks, [&](const synth::BlinkEvent& b) { return b.last >= first && b.first < end; });
}

void SynthSession::Impl::buildSchedule() {
    const int r = options.ramp_frames;
    const int h = options.hold_frames;
    schedule.rest = holdRange(0, options.rest_frames);
    int start = options.rest_frames;
    for (std::size_t g = 0; g < layout.groups.size(); ++g) {
        schedule.groups.push_back(holdRange(start + r, h));
        start += 2 * r + h;
    }
    for (int k = 0; k < eyeStepsOf(layout, options); ++k) {
        schedule.eye_steps.push_back(holdRange(start + r, h));
        start += 2 * r + h;
    }
    schedule.performance_start = start;
    schedule.total_frames = start + options.performance_frames;
}

void SynthSession::Impl::calibrationWeights() {
    const int r = options.ramp_frames;
    const int h = options.hold_frames;
    const std::size_t nb = layout.blendshapes.size();
    for (std::size_t g = 0; g < layout.groups.size(); ++g) {
        const int start = options.rest_frames + static_cast<int>(g) * (2 * r + h);
        for (int k = 0; k < 2 * r + h; ++k) {
            double w = 1.0;
            if (k < r) w = smoothstep(static_cast<double>(k + 1) / (r + 1));
            if (k >= r + h) w = smoothstep(1.0 - static_cast<double>(k - r - h + 1) / (r + 1));
            float* row = &weights[static_cast<std::size_t>(start + k) * nb];
            for (std::size_t j = 0; j < nb; ++j) {
                if (layout.blendshapes[j].group == static_cast<int>(g)) row[j] = static_cast<float>(w);
            }
        }
    }
}

void SynthSession::Impl::performanceWeights() {
    const int n = options.performance_frames;
    if (n == 0) return;
    const std::size_t nb = layout.blendshapes.size();
    const double duration = n / options.fps;
    synth::Rng rng(synth::mix64(options.seed ^ 0x9E7F0ULL));
    std::vector<Wobble> base;
    for (std::size_t j = 0; j < nb; ++j) {
        synth::Rng own(synth::hashName(layout.blendshapes[j].name, options.seed));
        base.emplace_back(own, 0.07, 0.5, 0.8);
    }
    const Speech speech(rng, duration);
    const std::vector<Event> events = drawEvents(rng, layout, duration);
    const auto pairs = opposingPairs(layout);
    const int jaw = layout.blendshapeIndex("jawOpen");
    std::vector<double> w(nb);
    for (int f = 0; f < n; ++f) {
        const double t = f / options.fps;
        const double fade = smoothstep(t / kFadeSeconds) * smoothstep((duration - t) / kFadeSeconds);
        // Mostly small: a wobble of unit scale, shifted down and scaled, is positive a third
        // of the time and peaks around 0.4.
        for (std::size_t j = 0; j < nb; ++j) w[j] = 0.22 * (base[j].at(t) - 0.5);
        for (const Event& e : events) {
            for (std::size_t j = 0; j < nb; ++j) {
                if (layout.blendshapes[j].group == e.group && (e.only < 0 || e.only == static_cast<int>(j))) {
                    w[j] = std::max(w[j], 0.0) + e.at(t);
                }
            }
        }
        if (jaw >= 0) w[jaw] = std::max(w[jaw], 0.0) + speech.at(t);
        for (const auto& [a, b] : pairs) {  // one signed signal, split
            const double v = std::max(w[a], 0.0) - std::max(w[b], 0.0);
            w[a] = std::max(v, 0.0);
            w[b] = std::max(-v, 0.0);
        }
        float* row = &weights[static_cast<std::size_t>(schedule.performance_start + f) * nb];
        for (std::size_t j = 0; j < nb; ++j) {
            const double v = std::min(w[j] * fade, 1.0);
            row[j] = v > 0.0 ? static_cast<float>(v) : 0.0F;  // never -0 (CSV would say "-0.000")
        }
    }
}

Vec2 SynthSession::Impl::shake(int frame, Vec2 p, const double* ph) const {
    // A helmet moves with the head: slow sway plus a faster tremor, and a slight roll about
    // the frame centre. Bounded by about shake_px at the face.
    const double a = options.shake_px;
    const double t = frame / options.fps;
    const double tx = a * (0.6 * std::sin(kTwoPi * 0.37 * t + ph[0]) + 0.25 * std::sin(kTwoPi * 1.1 * t + ph[1]));
    const double ty = a * (0.6 * std::sin(kTwoPi * 0.29 * t + ph[2]) + 0.25 * std::sin(kTwoPi * 0.9 * t + ph[3]));
    const double angle = (0.15 * a / 400.0) * std::sin(kTwoPi * 0.21 * t + ph[4]);
    const double cx = options.width / 2.0;
    const double cy = options.height / 2.0;
    const double dx = p.x - cx;
    const double dy = p.y - cy;
    const double c = std::cos(angle);
    const double s = std::sin(angle);
    return {static_cast<float>(cx + c * dx - s * dy + tx), static_cast<float>(cy + s * dx + c * dy + ty)};
}

void SynthSession::Impl::markerTruth() {
    const std::size_t nm = layout.markers.size();
    const std::size_t nb = layout.blendshapes.size();
    synth::Rng rng(synth::mix64(options.seed ^ 0x5A4EULL));
    double phases[5];
    for (double& p : phases) p = rng.uniform(0.0, kTwoPi);
    markers.resize(static_cast<std::size_t>(schedule.total_frames) * nm);
    for (int f = 0; f < schedule.total_frames; ++f) {
        const std::span<const float> w(&weights[static_cast<std::size_t>(f) * nb], nb);
        const std::span<Vec2> out(&markers[static_cast<std::size_t>(f) * nm], nm);
        model.pose(w, out);
        for (Vec2& p : out) p = shake(f, p, phases);
    }
}

SynthSession::SynthSession(const Layout& layout, const SynthOptions& options)
    : impl_(std::make_unique<Impl>(layout, options)) {}

SynthSession::~SynthSession() = default;

const SynthSchedule& SynthSession::schedule() const { return impl_->schedule; }

const SynthOptions& SynthSession::options() const { return impl_->options; }

int SynthSession::frameCount() const { return impl_->schedule.total_frames; }

int SynthSession::calibrationLength(const Layout& layout, const SynthOptions& options) {
    return options.rest_frames + (static_cast<int>(layout.groups.size()) + eyeStepsOf(layout, options)) *
                                     (2 * options.ramp_frames + options.hold_frames);
}

void SynthSession::truth(int frame, std::span<float> weights, std::span<Vec2> markers) const {
    const std::size_t nb = impl_->layout.blendshapes.size();
    const std::size_t nm = impl_->layout.markers.size();
    if (frame < 0 || frame >= frameCount() || weights.size() < nb || markers.size() < nm) {
        throw Error("synthetic session: truth(" + std::to_string(frame) + ") out of range");
    }
    std::copy_n(&impl_->weights[static_cast<std::size_t>(frame) * nb], nb, weights.begin());
    std::copy_n(&impl_->markers[static_cast<std::size_t>(frame) * nm], nm, markers.begin());
}

void SynthSession::render(int frame, std::span<std::uint8_t> dst) {
    if (frame < 0 || frame >= frameCount()) {
        throw Error("synthetic session: frame " + std::to_string(frame) + " out of range");
    }
    const std::size_t nm = impl_->layout.markers.size();
    renderMarkers(std::span<const Vec2>(&impl_->markers[static_cast<std::size_t>(frame) * nm], nm),
                  impl_->eyes.frames[static_cast<std::size_t>(frame)], frame, dst);
}

void SynthSession::renderMarkers(std::span<const Vec2> centres, int noise_frame,
                                 std::span<std::uint8_t> dst) {
    renderMarkers(centres, synth::EyePair{}, noise_frame, dst);
}

void SynthSession::renderMarkers(std::span<const Vec2> centres, const synth::EyePair& eyes,
                                 int noise_frame, std::span<std::uint8_t> dst) {
    const std::size_t bytes = static_cast<std::size_t>(impl_->options.width) * impl_->options.height * 2;
    if (dst.size() < bytes) throw Error("synthetic session: frame buffer too small");
    impl_->renderer.render(centres, eyes, static_cast<std::uint64_t>(noise_frame), dst.first(bytes));
}

const synth::EyePair& SynthSession::eyes(int frame) const {
    if (frame < 0 || frame >= frameCount()) {
        throw Error("synthetic session: eyes(" + std::to_string(frame) + ") out of range");
    }
    return impl_->eyes.frames[static_cast<std::size_t>(frame)];
}

synth::EyeTruth SynthSession::eyeTruth(int frame, synth::EyeSide side) const {
    return impl_->renderer.eyeTruth(side, eyes(frame)[side]);
}

synth::EyeTruth SynthSession::eyeTruthOf(synth::EyeSide side, const synth::EyeState& state) const {
    return impl_->renderer.eyeTruth(side, state);
}

Rect SynthSession::eyeBox(synth::EyeSide side) const { return impl_->renderer.eyeBox(side); }

const std::vector<synth::BlinkEvent>& SynthSession::blinks() const { return impl_->eyes.blinks; }

FrameRange holdRange(int first, int n) {
    FrameRange r{first, first + n - 1};
    if (n >= kSettleFrames + 3) {
        r.first += kSettleFrames;
        r.last -= 1;
    }
    return r;
}

}  // namespace facebox
