// Eye calibration and the eye channels (see eye_solver.hpp).
#include "pipeline/eye_solver.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <utility>

namespace facebox {
namespace {

constexpr float kDegree = 0.017453292F;
// Without the look steps: the pupil's image moves this many iris radii per unit sine of the
// gaze angle (an eyeball's centre of rotation sits about 1.8-2.5 iris radii behind the iris).
constexpr float kTypicalDepth = 2.0F;
// Gaze further than this many times the calibration marks' angles (their sines) is rejected.
constexpr float kImplausible = 2.0F;

float clamp01(float v) { return v > 0.0F ? std::min(v, 1.0F) : 0.0F; }

float dot(Vec2 a, Vec2 b) { return a.x * b.x + a.y * b.y; }

float median(std::vector<float>& v) {
    if (v.empty()) return 0.0F;
    const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
    std::nth_element(v.begin(), mid, v.end());
    return *mid;
}

// r = x1 * c1 + x2 * c2 with x1, x2 >= 0, least squares.
Vec2 nonNegative2(Vec2 c1, Vec2 c2, Vec2 r) {
    const float det = c1.x * c2.y - c2.x * c1.y;
    auto alone = [&](Vec2 c) {
        const float n = dot(c, c);
        return n > 1e-6F ? std::max(0.0F, dot(r, c) / n) : 0.0F;
    };
    if (std::abs(det) > 1e-4F * std::max(dot(c1, c1), dot(c2, c2))) {
        const float x1 = (r.x * c2.y - c2.x * r.y) / det;
        const float x2 = (c1.x * r.y - r.x * c1.y) / det;
        if (x1 >= 0.0F && x2 >= 0.0F) return {x1, x2};
    }
    // The best on either edge of the cone.
    const float a = alone(c1);
    const float b = alone(c2);
    const Vec2 ea{r.x - a * c1.x, r.y - a * c1.y};
    const Vec2 eb{r.x - b * c2.x, r.y - b * c2.y};
    return dot(ea, ea) <= dot(eb, eb) ? Vec2{a, 0.0F} : Vec2{0.0F, b};
}

const char* stepWhat(int step) {
    static constexpr std::array<const char*, kEyeStepCount> kWhat = {
        "look-left", "look-right", "look-up", "look-down", "closed", "wide", "squint"};
    return kWhat[static_cast<std::size_t>(step)];
}

}  // namespace

const char* eyeSideName(EyeSide side) { return side == EyeSide::Left ? "left" : "right"; }

std::string eyeChannelName(EyeSide side, int channel) {
    return std::string(kEyeChannelStems[static_cast<std::size_t>(channel)]) +
           (side == EyeSide::Left ? "Left" : "Right");
}

std::string eyeAngleName(EyeSide side, int angle) {
    return std::string(eyeSideName(side)) + (angle == 0 ? "EyeYaw" : "EyePitch");
}

const char* eyeStepName(EyeStep step) {
    static constexpr std::array<const char*, kEyeStepCount> kNames = {
        "eyes_look_left", "eyes_look_right", "eyes_look_up", "eyes_look_down",
        "eyes_closed",    "eyes_wide",       "eyes_squint"};
    return kNames[static_cast<std::size_t>(step)];
}

const char* eyeStepInstruction(EyeStep step) {
    switch (step) {
        case EyeStep::LookLeft:
            return "keep the head still and look at the mark on your LEFT";
        case EyeStep::LookRight:
            return "keep the head still and look at the mark on your RIGHT";
        case EyeStep::LookUp:
            return "keep the head still and look at the mark ABOVE";
        case EyeStep::LookDown:
            return "keep the head still and look at the mark BELOW";
        case EyeStep::Closed:
            return "close both eyes gently";
        case EyeStep::Wide:
            return "open both eyes as wide as they go, looking ahead";
        case EyeStep::Squint:
            return "squint both eyes (raise the lower lids), looking ahead";
    }
    return "";
}

int eyeStepIndex(const std::string& name) {
    for (int k = 0; k < kEyeStepCount; ++k) {
        if (name == eyeStepName(static_cast<EyeStep>(k))) return k;
    }
    return -1;
}

// ---------------------------------------------------------------------------------------------

EyeAccumulator::EyeAccumulator(std::size_t eyes, std::size_t capacity)
    : eyes_(eyes), rows_(eyes) {
    for (auto& r : rows_) r.reserve(capacity);
}

void EyeAccumulator::reset() {
    frames_ = 0;
    for (auto& r : rows_) r.clear();
}

void EyeAccumulator::add(std::span<const EyeObservation> eyes, const Similarity& slip) {
    for (std::size_t e = 0; e < eyes_ && e < eyes.size(); ++e) {
        const EyeObservation& o = eyes[e];
        Row row;
        row.pupil = slip.undo(o.pupil);
        row.upper = slip.undo({o.pupil.x, o.upper_lid}).y;
        row.lower = slip.undo({o.pupil.x, o.lower_lid}).y;
        row.iris = o.iris_radius;
        row.found = o.found;
        rows_[e].push_back(row);
    }
    ++frames_;
}

EyeSample EyeAccumulator::sample(std::size_t eye) const {
    EyeSample s;
    const std::vector<Row>& rows = rows_[eye];
    s.frames = static_cast<int>(rows.size());
    if (rows.empty()) return s;
    std::vector<float> x, y, iris, upper, lower;
    for (const Row& r : rows) {
        upper.push_back(r.upper);
        lower.push_back(r.lower);
        if (!r.found) continue;
        x.push_back(r.pupil.x);
        y.push_back(r.pupil.y);
        iris.push_back(r.iris);
    }
    s.found = static_cast<float>(x.size()) / static_cast<float>(rows.size());
    if (x.empty()) {
        // Never found (closed): the pupil it held.
        for (const Row& r : rows) {
            x.push_back(r.pupil.x);
            y.push_back(r.pupil.y);
        }
    }
    s.pupil = {median(x), median(y)};
    s.upper_lid = median(upper);
    s.lower_lid = median(lower);
    s.iris_radius = median(iris);
    return s;
}

// ---------------------------------------------------------------------------------------------

std::vector<std::string> assessEyes(const Layout& layout, std::span<const EyeProfile> eyes) {
    std::vector<std::string> out;
    char buf[256];
    for (std::size_t e = 0; e < eyes.size(); ++e) {
        const EyeProfile& p = eyes[e];
        const char* side = eyeSideName(p.side);
        // The rest pupil near the window's edge: the window sits off the eye (the measurement
        // may have taken a brow or a shadow), or the eye will leave it when it looks away.
        if (e < layout.eyes.size() && p.rest.frames > 0 && p.rest.found > 0.0F) {
            const EyeDef& def = layout.eyes[e];
            Vec2 centre{};
            for (const int a : def.anchors) centre = centre + layout.markers[static_cast<std::size_t>(a)].at;
            centre = (1.0F / static_cast<float>(std::max<std::size_t>(1, def.anchors.size()))) * centre +
                     def.offset;
            const float dx = p.rest.pupil.x - centre.x;
            const float dy = p.rest.pupil.y - centre.y;
            if (std::abs(dx) > 0.3F * static_cast<float>(def.window_w) ||
                std::abs(dy) > 0.3F * static_cast<float>(def.window_h)) {
                std::snprintf(buf, sizeof buf,
                              "%s eye: at rest the pupil is %.0f, %.0f px from its window's "
                              "centre: move the [[eye]] offset onto the eye",
                              side, static_cast<double>(dx), static_cast<double>(dy));
                out.emplace_back(buf);
            }
        }
        if (p.rest.frames > 0 && p.rest.found < 0.7F) {
            std::snprintf(buf, sizeof buf,
                          "%s eye: pupil not found in %.0f %% of the rest frames (check the "
                          "[[eye]] window and the light)",
                          side, 100.0 * (1.0 - p.rest.found));
            out.emplace_back(buf);
        }
        bool any = false;
        for (const EyeSample& s : p.steps) any = any || s.frames > 0;
        if (!any) {
            out.push_back(std::string(side) +
                          " eye: no eye steps calibrated: gaze and lids assume a typical eye");
            continue;
        }
        const float iris = p.rest.iris_radius > 0.0F ? p.rest.iris_radius : 5.0F;
        const float aperture = p.rest.lower_lid - p.rest.upper_lid;
        for (int k = 0; k < kEyeStepCount; ++k) {
            const EyeSample& s = p.steps[static_cast<std::size_t>(k)];
            if (s.frames == 0) {
                std::snprintf(buf, sizeof buf, "%s eye: the %s step was not captured", side,
                              stepWhat(k));
                out.emplace_back(buf);
                continue;
            }
            const auto step = static_cast<EyeStep>(k);
            if (step == EyeStep::Closed) {
                const float closed = s.lower_lid - s.upper_lid;
                if (aperture > 0.0F && closed > 0.5F * aperture) {
                    std::snprintf(buf, sizeof buf,
                                  "%s eye: closed, the lids are still %.1f px apart (%.0f %% of "
                                  "the open eye): blinks will read weak",
                                  side, static_cast<double>(closed),
                                  100.0 * static_cast<double>(closed / aperture));
                    out.emplace_back(buf);
                }
                continue;
            }
            if (s.found < 0.7F) {
                std::snprintf(buf, sizeof buf, "%s eye: pupil not found in %.0f %% of the %s frames",
                              side, 100.0 * (1.0 - s.found), stepWhat(k));
                out.emplace_back(buf);
            }
            if (k > static_cast<int>(EyeStep::LookDown)) continue;
            const Vec2 d{s.pupil.x - p.rest.pupil.x, s.pupil.y - p.rest.pupil.y};
            const float moved = std::sqrt(dot(d, d));
            // The direction each look must move the pupil's image (the actor's left is the
            // picture's +x, up is -y).
            static constexpr std::array<Vec2, 4> kWay = {
                Vec2{1.0F, 0.0F}, Vec2{-1.0F, 0.0F}, Vec2{0.0F, -1.0F}, Vec2{0.0F, 1.0F}};
            if (moved < 0.3F * iris) {
                std::snprintf(buf, sizeof buf,
                              "%s eye: the %s step moved the pupil only %.1f px: gaze that way "
                              "will be noisy",
                              side, stepWhat(k), static_cast<double>(moved));
                out.emplace_back(buf);
            } else if (dot(d, kWay[static_cast<std::size_t>(k)]) < 0.5F * moved) {
                std::snprintf(buf, sizeof buf,
                              "%s eye: the %s step moved the pupil the other way (is the "
                              "picture mirrored, or were the marks swapped?)",
                              side, stepWhat(k));
                out.emplace_back(buf);
            }
        }
    }
    return out;
}

void attachEyes(Profile& profile, const Layout& layout, std::vector<EyeProfile> eyes) {
    profile.eyes = std::move(eyes);
    for (std::string& w : assessEyes(layout, profile.eyes)) {
        profile.quality.warnings.push_back(std::move(w));
    }
}

// ---------------------------------------------------------------------------------------------

EyeMap makeEyeMap(const EyeProfile& p, const EyeParams& params) {
    EyeMap m;
    m.side = p.side;
    m.rest = p.rest.pupil;
    m.upper0 = p.rest.upper_lid;
    m.lower0 = p.rest.lower_lid;
    const float side = std::sin(params.look_side_deg * kDegree);
    const float up = std::sin(params.look_up_deg * kDegree);
    const float down = std::sin(params.look_down_deg * kDegree);
    m.sines = {side, -side, up, -down};
    const auto step = [&](EyeStep s) -> const EyeSample& {
        return p.steps[static_cast<std::size_t>(s)];
    };
    m.gaze_calibrated = true;
    for (int k = 0; k < 4; ++k) {
        const EyeSample& s = p.steps[static_cast<std::size_t>(k)];
        m.gaze_calibrated = m.gaze_calibrated && s.frames > 0 && s.found > 0.0F;
    }
    if (m.gaze_calibrated) {
        for (int k = 0; k < 4; ++k) {
            const Vec2 at = p.steps[static_cast<std::size_t>(k)].pupil;
            m.dir[static_cast<std::size_t>(k)] = {at.x - m.rest.x, at.y - m.rest.y};
        }
    }
    // A look that did not move the pupil (not captured, or a failed capture) cannot be
    // inverted: a typical eye in its place.
    const float depth = kTypicalDepth * (p.rest.iris_radius > 0.0F ? p.rest.iris_radius : 10.0F);
    const std::array<Vec2, 4> typical = {Vec2{depth * side, 0.0F}, Vec2{-depth * side, 0.0F},
                                         Vec2{0.0F, -depth * up}, Vec2{0.0F, depth * down}};
    for (int k = 0; k < 4; ++k) {
        Vec2& d = m.dir[static_cast<std::size_t>(k)];
        if (!m.gaze_calibrated || dot(d, d) < 0.25F) d = typical[static_cast<std::size_t>(k)];
    }

    // The open lids against the pupil's vertical offset: a line through the rest pose, its
    // slope from the other open steps (looks and wide/squint do not count: they move lids).
    float sdd = 0, sdu = 0, sdl = 0;
    for (const EyeStep s : {EyeStep::LookLeft, EyeStep::LookRight, EyeStep::LookUp,
                            EyeStep::LookDown}) {
        const EyeSample& e = step(s);
        if (e.frames == 0 || e.found <= 0.0F) continue;
        const float dy = e.pupil.y - m.rest.y;
        sdd += dy * dy;
        sdu += dy * (e.upper_lid - m.upper0);
        sdl += dy * (e.lower_lid - m.lower0);
    }
    if (sdd > 1.0F) {
        m.upper_slope = sdu / sdd;
        m.lower_slope = sdl / sdd;
    }
    const float aperture = std::max(2.0F, m.lower0 - m.upper0);
    const auto displacement = [&](const EyeSample& e) {
        const float dy = e.pupil.y - m.rest.y;
        return Vec2{e.upper_lid - (m.upper0 + m.upper_slope * dy),
                    e.lower_lid - (m.lower0 + m.lower_slope * dy)};
    };
    m.closed = step(EyeStep::Closed).frames > 0
                   ? Vec2{step(EyeStep::Closed).upper_lid, step(EyeStep::Closed).lower_lid}
                   : Vec2{m.upper0 + 0.7F * aperture, m.lower0 - 0.2F * aperture};
    m.wide = step(EyeStep::Wide).frames > 0 ? displacement(step(EyeStep::Wide))
                                            : Vec2{-0.3F * aperture, 0.0F};
    m.squint = step(EyeStep::Squint).frames > 0 ? displacement(step(EyeStep::Squint))
                                                : Vec2{0.05F * aperture, -0.3F * aperture};
    // Each must move its lid the expected way by a pixel at least, or its typical self.
    if (m.closed.x < m.upper0 + 1.0F) m.closed = {m.upper0 + 0.7F * aperture, m.lower0 - 0.2F * aperture};
    if (m.wide.x > -0.5F) m.wide = {-0.3F * aperture, 0.0F};
    if (m.squint.y > -0.5F) m.squint = {0.05F * aperture, -0.3F * aperture};
    return m;
}

EyeSolver::EyeSolver(const Layout& layout, const EyeParams& params)
    : params_(params),
      count_(layout.eyes.size()),
      sides_(layout.eyes.size()),
      gaze_(layout.eyes.size()),
      smoothed_(layout.eyes.size()),
      filter_(params.min_cutoff_hz, params.beta, params.d_cutoff_hz, layout.eyes.size()) {
    for (std::size_t e = 0; e < count_; ++e) sides_[e] = layout.eyes[e].side;
}

void EyeSolver::setProfile(std::span<const EyeProfile> eyes) {
    maps_.clear();
    if (eyes.size() != count_ || eyes.empty()) return;
    for (std::size_t e = 0; e < count_; ++e) {
        if (eyes[e].side != sides_[e]) return;  // made for other [[eye]]s
    }
    for (const EyeProfile& p : eyes) maps_.push_back(makeEyeMap(p, params_));
    reset();
}

void EyeSolver::reset() {
    std::fill(gaze_.begin(), gaze_.end(), Vec2{});
    filter_.reset();
}

void EyeSolver::solve(std::span<const EyeObservation> eyes, const Similarity& slip,
                      std::int64_t timestamp_ns, std::span<float> channels,
                      std::span<float> angles) {
    std::fill(channels.begin(), channels.end(), 0.0F);
    std::fill(angles.begin(), angles.end(), 0.0F);
    if (maps_.empty()) return;
    const std::size_t n = std::min({count_, eyes.size(), channels.size() / kEyeChannelsPerEye,
                                    angles.size() / kEyeAnglesPerEye});
    for (std::size_t e = 0; e < n; ++e) {
        const EyeMap& m = maps_[e];
        const EyeObservation& o = eyes[e];
        const Vec2 p = slip.undo(o.pupil);
        if (o.found) {
            // The quadrant whose two directions write the offset with non-negative parts.
            const Vec2 d{p.x - m.rest.x, p.y - m.rest.y};
            float best = -1e30F, sy = 0.0F, sp = 0.0F;
            for (int h = 0; h < 2; ++h) {
                for (int v = 2; v < 4; ++v) {
                    const Vec2 a = m.dir[static_cast<std::size_t>(h)];
                    const Vec2 b = m.dir[static_cast<std::size_t>(v)];
                    const float det = a.x * b.y - b.x * a.y;
                    if (std::abs(det) < 1e-6F) continue;
                    const float x = (d.x * b.y - b.x * d.y) / det;
                    const float y = (a.x * d.y - d.x * a.y) / det;
                    const float score = std::min(x, y);
                    if (score > best) {
                        best = score;
                        sy = x * m.sines[static_cast<std::size_t>(h)];
                        sp = y * m.sines[static_cast<std::size_t>(v)];
                    }
                }
            }
            // A pupil further out than twice the calibrated marks in its quadrant is not a
            // pupil (a brow, a lash line, a shadow the measurement took): the gaze holds.
            if (best > -0.25F && std::abs(sy) <= kImplausible * std::abs(m.sines[0]) &&
                std::abs(sp) <= kImplausible * std::max(m.sines[2], -m.sines[3])) {
                const float pitch = std::asin(std::clamp(sp, -0.99F, 0.99F));
                const float yaw = std::asin(std::clamp(sy / std::cos(pitch), -0.99F, 0.99F));
                gaze_[e] = {yaw / kDegree, pitch / kDegree};
            }
        }
        // Lids against where the open lids sit for this gaze.
        const float dy = p.y - m.rest.y;
        const float u = slip.undo({o.pupil.x, o.upper_lid}).y;
        const float l = slip.undo({o.pupil.x, o.lower_lid}).y;
        const Vec2 open{m.upper0 + m.upper_slope * dy, m.lower0 + m.lower_slope * dy};
        const Vec2 r{u - open.x, l - open.y};
        float* c = &channels[e * kEyeChannelsPerEye];
        if (r.x >= 0.0F) {
            const Vec2 closing{std::max(1.0F, m.closed.x - open.x), m.closed.y - open.y};
            const Vec2 x = nonNegative2(closing, m.squint, r);
            c[Blink] = clamp01(x.x);
            c[Squint] = clamp01(x.y);
        } else {
            const Vec2 x = nonNegative2(m.wide, m.squint, r);
            c[Wide] = clamp01(x.x);
            c[Squint] = clamp01(x.y);
        }
    }
    std::copy(gaze_.begin(), gaze_.end(), smoothed_.begin());
    if (params_.smoothing) filter_.apply(gaze_, timestamp_ns, smoothed_);
    const float full = std::max(1.0F, params_.look_full_deg);
    for (std::size_t e = 0; e < n; ++e) {
        const float yaw = smoothed_[e].x;
        const float pitch = smoothed_[e].y;
        float* c = &channels[e * kEyeChannelsPerEye];
        // Toward the nose: the picture's -x for the left eye, +x for the right.
        const float in = maps_[e].side == EyeSide::Left ? -yaw : yaw;
        c[LookIn] = clamp01(in / full);
        c[LookOut] = clamp01(-in / full);
        c[LookUp] = clamp01(pitch / full);
        c[LookDown] = clamp01(-pitch / full);
        angles[e * kEyeAnglesPerEye] = yaw * kDegree;
        angles[e * kEyeAnglesPerEye + 1] = pitch * kDegree;
    }
}

}  // namespace facebox
