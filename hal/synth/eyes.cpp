// Synthetic eyes: geometry, behaviour and channels (see eyes.hpp).
//
// The behaviour is drawn as a list of segments on a continuous clock and sampled at the frame
// times, so a session at another rate shows the same behaviour (a 100 ms blink is 3 frames at
// 30 fps, 6 at 60).
#include "hal/synth/eyes.hpp"

#include <algorithm>
#include <cmath>

#include "hal/synth/random.hpp"

namespace facebox::synth {
namespace {

constexpr double kPi = 3.141592653589793;
constexpr double kDeg = kPi / 180.0;
// Gaze range of the generator, radians.
constexpr double kYawMax = 25.0 * kDeg;
constexpr double kPitchUp = 15.0 * kDeg;
constexpr double kPitchDown = -22.0 * kDeg;

float clamp01(float v) {
    return std::clamp(v, 0.0F, 1.0F);
}

double smoothstep(double t) {
    t = std::clamp(t, 0.0, 1.0);
    return t * t * (3.0 - 2.0 * t);
}

// Minimum-jerk position profile of a saccade, 0..1.
double minimumJerk(double t) {
    t = std::clamp(t, 0.0, 1.0);
    return t * t * t * (10.0 - 15.0 * t + 6.0 * t * t);
}

struct GazeSegment {
    double t0, t1;
    double yaw0, pitch0, yaw1, pitch1;
    bool saccade;
};

void clampGaze(double& yaw, double& pitch) {
    yaw = std::clamp(yaw, -kYawMax, kYawMax);
    pitch = std::clamp(pitch, kPitchDown, kPitchUp);
}

std::vector<GazeSegment> drawGaze(Rng& rng, double duration) {
    std::vector<GazeSegment> segs;
    double t = 0.0;
    double yaw = 0.0;
    double pitch = 0.0;
    while (t < duration) {
        // A fixation (slow drift) or a slow pursuit, then a saccade.
        const bool pursuit = rng.uniform() < 0.2;
        const double len = pursuit ? rng.uniform(0.6, 2.0) : rng.uniform(0.15, 1.2);
        const double speed = (pursuit ? rng.uniform(5.0, 20.0) : rng.uniform(0.0, 0.5)) * kDeg;
        const double dir = rng.uniform(0.0, 2.0 * kPi);
        double y1 = yaw + speed * len * std::cos(dir);
        double p1 = pitch + speed * len * std::sin(dir);
        clampGaze(y1, p1);
        segs.push_back({t, t + len, yaw, pitch, y1, p1, false});
        t += len;
        yaw = y1;
        pitch = p1;
        // Saccade: mostly small, sometimes large; large ones tend back toward the centre.
        double ty = 0.0;
        double tp = 0.0;
        if (rng.uniform() < 0.3) {
            ty = rng.uniform(-kYawMax, kYawMax);
            tp = rng.uniform(kPitchDown, kPitchUp);
        } else {
            const double amp = rng.uniform(2.0, 15.0) * kDeg;
            const double a = rng.uniform(0.0, 2.0 * kPi);
            ty = yaw + amp * std::cos(a);
            tp = pitch + amp * std::sin(a);
        }
        clampGaze(ty, tp);
        const double amp_deg = std::hypot(ty - yaw, tp - pitch) / kDeg;
        const double sl = 0.021 + 0.0022 * amp_deg;
        segs.push_back({t, t + sl, yaw, pitch, ty, tp, true});
        t += sl;
        yaw = ty;
        pitch = tp;
    }
    return segs;
}

struct Blink {
    double start, close, hold, open, peak;
    [[nodiscard]] double end() const { return start + close + hold + open; }
    [[nodiscard]] double at(double t) const {
        const double u = t - start;
        if (u <= 0.0 || u >= close + hold + open) return 0.0;
        if (u < close) return peak * smoothstep(u / close);
        if (u < close + hold) return peak;
        return peak * (1.0 - smoothstep((u - close - hold) / open));
    }
};

std::vector<Blink> drawBlinks(Rng& rng, double duration) {
    std::vector<Blink> blinks;
    double t = rng.uniform(0.3, 2.5);
    while (t < duration) {
        const double len = rng.uniform(0.10, 0.30);
        const bool partial = rng.uniform() < 0.25;
        const double peak = partial ? rng.uniform(0.6, 0.85) : 1.0;
        const double hold = partial ? 0.0 : std::min(0.03, 0.2 * len);
        // Lids close fast and open slower (about a third / two thirds).
        const double close = 0.35 * (len - hold);
        blinks.push_back({t, close, hold, len - hold - close, peak});
        t += std::max(rng.uniform(1.0, 5.7), len + 0.2);
    }
    return blinks;
}

struct Episode {
    double start, len, ramp, amp_left, amp_right;
    bool wide;
    [[nodiscard]] double at(double t) const {
        const double u = t - start;
        if (u <= 0.0 || u >= len) return 0.0;
        return smoothstep(u / ramp) * smoothstep((len - u) / ramp);
    }
};

std::vector<Episode> drawEpisodes(Rng& rng, double duration) {
    std::vector<Episode> eps;
    double t = rng.uniform(2.0, 6.0);
    while (t < duration) {
        const bool wide = rng.uniform() < 0.5;
        const double amp = wide ? rng.uniform(0.3, 0.9) : rng.uniform(0.3, 0.6);
        const double len = rng.uniform(0.8, 2.5);
        eps.push_back({t, len, 0.3, amp, amp * rng.uniform(0.85, 1.0), wide});
        t += len + rng.uniform(3.0, 10.0);
    }
    return eps;
}

}  // namespace

const std::array<const char*, kEyeChannelCount> kEyeChannelNames = {
    "eyeBlinkLeft",    "eyeLookDownLeft", "eyeLookInLeft",  "eyeLookOutLeft",   "eyeLookUpLeft",
    "eyeSquintLeft",   "eyeWideLeft",     "eyeBlinkRight",  "eyeLookDownRight", "eyeLookInRight",
    "eyeLookOutRight", "eyeLookUpRight",  "eyeSquintRight", "eyeWideRight"};

std::array<float, kEyeChannelCount> eyeChannels(const EyePair& eyes) {
    std::array<float, kEyeChannelCount> out{};
    for (int side = 0; side < 2; ++side) {
        const EyeState& e = eyes.eye[side];
        // Toward the nose is the picture's -x for the left eye (picture right), +x for the right.
        const float in = side == 0 ? -e.yaw : e.yaw;
        float* o = &out[static_cast<std::size_t>(side) * 7];
        o[0] = clamp01(e.blink);
        o[1] = clamp01(-e.pitch / kLookFullScale);
        o[2] = clamp01(in / kLookFullScale);
        o[3] = clamp01(-in / kLookFullScale);
        o[4] = clamp01(e.pitch / kLookFullScale);
        o[5] = clamp01(e.squint);
        o[6] = clamp01(e.wide);
    }
    return out;
}

EyeState eyeStepTarget(int k, float side_deg, float up_deg, float down_deg) {
    constexpr float kDeg = 0.017453292F;
    EyeState t;
    switch (k) {
        case 0: t.yaw = side_deg * kDeg; break;  // the actor's left: the picture's +x
        case 1: t.yaw = -side_deg * kDeg; break;
        case 2: t.pitch = up_deg * kDeg; break;
        case 3: t.pitch = -down_deg * kDeg; break;
        case 4: t.blink = 1.0F; break;
        case 5: t.wide = 1.0F; break;
        default: t.squint = 1.0F; break;
    }
    return t;
}

EyeGeometry eyeGeometry(EyeSide side) {
    EyeGeometry g;
    // The face's eyes sit 110 reference px either side of the midline (render.cpp).
    g.centre = {side == EyeSide::Left ? 750.0F : 530.0F, 295.0F};
    return g;
}

// An almond, a little fuller than an ellipse.
float lidProfile(const EyeGeometry& g, float x) {
    const float u = (x - g.centre.x) / g.half_width;
    const float v = 1.0F - u * u;
    return v <= 0.0F ? 0.0F : std::pow(v, 0.6F);
}

EyeShape eyeShape(const EyeGeometry& g, const EyeState& s) {
    const float depth = std::sqrt(g.ball * g.ball - g.iris * g.iris);  // the limbus plane
    const float gx = std::sin(s.yaw) * std::cos(s.pitch);
    const float gy = -std::sin(s.pitch);
    EyeShape shape;
    shape.pupil = {g.centre.x + depth * gx, g.centre.y + depth * gy};
    const float follow = depth * gy;  // the pupil's vertical travel, + down
    const float up =
        std::max(1.0F, g.upper_open + 5.0F * s.wide - 2.0F * s.squint - 0.45F * follow);
    const float down = std::max(1.0F, g.lower_open - 5.0F * s.squint + 0.25F * follow);
    const float c = clamp01(s.blink);
    shape.upper_y = g.centre.y - (up + (-g.meet - up) * c);
    shape.lower_y = g.centre.y + (down + (g.meet - down) * c);
    return shape;
}

float upperLidAt(const EyeGeometry& g, const EyeShape& shape, float x) {
    const float corner = g.centre.y + g.corner_drop;
    return corner + (shape.upper_y - corner) * lidProfile(g, x);
}

float lowerLidAt(const EyeGeometry& g, const EyeShape& shape, float x) {
    const float corner = g.centre.y + g.corner_drop;
    return corner + (shape.lower_y - corner) * lidProfile(g, x);
}

EyeTimeline generateEyeMotion(int frames, double fps, std::uint64_t seed) {
    EyeTimeline out;
    if (frames <= 0 || !(fps > 0.0)) return out;
    Rng rng(mix64(seed ^ 0xE1E5ULL));
    const double duration = frames / fps + 1.0;
    const std::vector<GazeSegment> gaze = drawGaze(rng, duration);
    const std::vector<Blink> blinks = drawBlinks(rng, duration);
    const std::vector<Episode> episodes = drawEpisodes(rng, duration);
    out.frames.resize(static_cast<std::size_t>(frames));
    std::size_t g = 0;
    std::size_t b = 0;
    std::size_t e = 0;
    int blink_of_last = -1;  // index into `blinks` of the event open at the previous frame
    for (int f = 0; f < frames; ++f) {
        const double t = f / fps;
        while (g + 1 < gaze.size() && gaze[g].t1 <= t) ++g;
        const GazeSegment& s = gaze[g];
        const double u = s.t1 > s.t0 ? (t - s.t0) / (s.t1 - s.t0) : 1.0;
        const double k = s.saccade ? minimumJerk(u) : std::clamp(u, 0.0, 1.0);
        const auto yaw = static_cast<float>(s.yaw0 + (s.yaw1 - s.yaw0) * k);
        const auto pitch = static_cast<float>(s.pitch0 + (s.pitch1 - s.pitch0) * k);
        while (b < blinks.size() && blinks[b].end() <= t) ++b;
        const double closure = b < blinks.size() ? blinks[b].at(t) : 0.0;
        while (e < episodes.size() && episodes[e].start + episodes[e].len <= t) ++e;
        EyePair& p = out.frames[static_cast<std::size_t>(f)];
        for (int side = 0; side < 2; ++side) {
            EyeState& st = p.eye[side];
            st.yaw = yaw;
            st.pitch = pitch;
            st.blink = static_cast<float>(closure);
            if (e < episodes.size()) {
                const Episode& ep = episodes[e];
                const auto v =
                    static_cast<float>(ep.at(t) * (side == 0 ? ep.amp_left : ep.amp_right));
                (ep.wide ? st.wide : st.squint) = v;
            }
        }
        if (closure > 0.0) {
            if (blink_of_last != static_cast<int>(b)) {
                out.blinks.push_back({f, f, 0.0F});
                blink_of_last = static_cast<int>(b);
            }
            BlinkEvent& ev = out.blinks.back();
            ev.last = f;
            ev.peak = std::max(ev.peak, static_cast<float>(closure));
        }
    }
    return out;
}

}  // namespace facebox::synth
