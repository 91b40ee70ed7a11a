// RigSession: the rig synth's timeline, layout, ground truth and frames (rig_session.hpp).
// Face Cap by Bannaflak (https://www.bannaflak.com/face-cap).
#include "hal/synth/rig_session.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "hal/synth/random.hpp"
#include "hal/synth/rig.hpp"
#include "hal/synth/rig_render.hpp"
#include "pipeline/error.hpp"

namespace facebox {
namespace {

using synth::Rig;
using synth::RigCamera;

constexpr double kTwoPi = 6.283185307179586;
constexpr double kFadeInSeconds = 0.5;  // the recording starts from the rest pose
constexpr double kGeneratedSeconds = 10.0;
constexpr float kEyeRadius = 0.012F;
constexpr float kInfF = std::numeric_limits<float>::infinity();
constexpr float kEyeBehind = 0.0095F;  // ball centre behind the opening's centroid (-z)
using EyeChannels = std::array<float, synth::kEyeChannelCount>;

double smoothstep(double t) {
    t = std::clamp(t, 0.0, 1.0);
    return t * t * (3.0 - 2.0 * t);
}


void check(bool ok, const std::string& what) {
    if (!ok) throw Error("rig synth: " + what);
}

void validate(const RigSynthOptions& o) {
    check(o.width >= 2 && o.width % 2 == 0 && o.height >= 2,
          "frame size must be at least 2x2 with an even width");
    check(o.fps > 0.0 && std::isfinite(o.fps), "fps must be > 0");
    check(o.noise_sigma >= 0.0 && o.noise_sigma <= 64.0, "noise sigma must be from 0 to 64");
    check(o.distance_m >= 0.05 && o.distance_m <= 5.0, "camera distance must be from 0.05 to 5 m");
    check(std::abs(o.tilt_deg) <= 60.0, "camera tilt must be within +-60 degrees");
    check(o.hfov_deg >= 10.0 && o.hfov_deg <= 150.0,
          "field of view must be from 10 to 150 degrees");
    check(o.dot_diameter_mm >= 0.5 && o.dot_diameter_mm <= 20.0,
          "dot diameter must be from 0.5 to 20 mm");
    check(o.speed >= 0.1 && o.speed <= 10.0, "speed must be from 0.1 to 10");
    check(o.performance_seconds >= 0.0, "performance length must be >= 0");
    check(o.performance_from_s >= 0.0, "performance start must be >= 0");
    check(o.rest_frames >= 1 && o.ramp_frames >= 0 && o.hold_frames >= 1, "bad calibration timing");
    check(o.exposure >= 0.0 && o.exposure <= 1.0, "exposure must be from 0 to 1 frame period");
    check(o.blur_samples >= 1 && o.blur_samples <= 64, "blur samples must be from 1 to 64");
    check(o.drift >= 0.0 && o.drift <= 0.9, "brightness drift must be from 0 to 0.9");
    check(o.white_balance >= 0.0 && o.white_balance <= 0.5,
          "white balance shift must be from 0 to 0.5");
    check(o.gain >= 0.1 && o.gain <= 2.0, "exposure gain must be from 0.1 to 2");
    check(o.slip_px >= 0.0 && o.slip_deg >= 0.0, "slip must be >= 0");
    for (const double k : o.lens)
        check(std::isfinite(k) && std::abs(k) < 10.0, "lens coefficients must be finite, |k| < 10");
}

// A weight pulse: raised-cosine rise, hold, raised-cosine fall.
struct Pulse {
    int target;
    double start, rise, hold, fall, amplitude;
    [[nodiscard]] double at(double t) const {
        const double u = t - start;
        if (u <= 0.0 || u >= rise + hold + fall) return 0.0;
        if (u < rise) return amplitude * 0.5 * (1.0 - std::cos(3.141592653589793 * u / rise));
        if (u < rise + hold) return amplitude;
        return amplitude * 0.5 * (1.0 + std::cos(3.141592653589793 * (u - rise - hold) / fall));
    }
};

}  // namespace

struct RigSession::Impl {
    RigSynthOptions o;
    Rig rig;
    Layout layout;
    std::vector<int> dots;     // rig vertex per marker
    std::vector<int> targets;  // rig target per layout blendshape
    RigCamera camera;          // at rest (no slip)
    SynthSchedule schedule;
    std::vector<float> rig_w;  // frame-major, rig targets per frame
    double phases[6] = {};
    std::unique_ptr<synth::RigRenderer> renderer;
    std::vector<float> rgb;
    std::vector<Eigen::Vector3f> verts;
    std::vector<float> amplitude;  // per layout group: the weight its calibration pose holds
    std::vector<std::vector<Eigen::Vector2i>>
        fans;  // per marker: the other two vertices of each triangle at its dot
    // Eyes: the rig target of each of the 14 eye channels (synth order; -1: none); per side
    // (synth::EyeSide) the opening's lid-margin vertices, its centroid, the ball's centre.
    std::array<int, synth::kEyeChannelCount> eye_targets{};
    std::array<std::vector<int>, 2> opening_verts;
    std::array<Eigen::Vector3f, 2> opening{};
    std::array<Eigen::Vector3f, 2> ball{};
    std::vector<synth::EyePair> eye_state;  // per frame
    std::vector<EyeChannels> eye_ch;        // per frame: the channels' truth
    std::vector<synth::BlinkEvent> blinks;
    std::vector<synth::RigRenderer::LashEdge> lash_edges;
    // Per frame, once rendered: each eye's (upper, lower) lid rows in the pupil's column.
    std::vector<std::array<float, 4>> lids;
    [[nodiscard]] Vec2 pupilAt(int side, const synth::EyeState& e, double t) const;

    Impl(const Layout& l, const RigSynthOptions& options);
    void findEyes();
    void buildLayout(const Layout& l);
    void eyeWindows();
    void pushEyes(std::span<float> row, const synth::EyePair& state);
    void pushRecordedEyes(std::span<const float> row);
    [[nodiscard]] synth::EyePair eyesAt(double frame_pos) const;
    void chooseAmplitudes();
    void buildCalibration();
    void buildPerformance();
    [[nodiscard]] int targetOf(const char* name) const;
    [[nodiscard]] RigCamera cameraAt(double t) const;
    void weightsAt(double frame_pos, std::span<float> out) const;
    [[nodiscard]] Eigen::Vector3f vertexAt(int v, std::span<const float> w) const;
    [[nodiscard]] Eigen::Vector3f dotAt(int marker, std::span<const float> w) const;
};

RigSession::Impl::Impl(const Layout& l, const RigSynthOptions& options)
    : o(options), rig((validate(options), Rig::load(options.rig_dir))) {
    camera.width = o.width;
    camera.height = o.height;
    camera.hfov_deg = o.hfov_deg;
    camera.distance_m = o.distance_m;
    camera.tilt_deg = o.tilt_deg;
    camera.lens = o.lens;
    synth::Rng rng(synth::mix64(o.seed ^ 0x51F7ULL));
    for (double& p : phases) p = rng.uniform(0.0, kTwoPi);
    findEyes();
    buildLayout(l);
    std::vector<MarkerColor> colors;
    for (const MarkerDef& m : layout.markers) colors.push_back(m.color);
    synth::RigRenderOptions ro;
    ro.dot_diameter_m = o.dot_diameter_mm / 1000.0;
    ro.noise_sigma = o.noise_sigma;
    ro.seed = o.seed;
    renderer = std::make_unique<synth::RigRenderer>(rig, dots, colors, ro, o.width, o.height);
    if (o.eyes) {
        renderer->setLashes(lash_edges);
    }
    rgb.resize(static_cast<std::size_t>(o.width) * o.height * 3);
    verts.resize(static_cast<std::size_t>(rig.vertexCount()));
    chooseAmplitudes();
    buildCalibration();
    buildPerformance();
}

// The openings: the lid margins are the mesh's open boundary (edges of one triangle) among the
// vertices eyeBlink_L / _R move (by more than 1 mm); without such a boundary, all of them.
void RigSession::Impl::findEyes() {
    for (std::size_t c = 0; c < synth::kEyeChannelCount; ++c)
        eye_targets[c] = rig.targetIndex(synth::kEyeChannelNames[c]);
    const auto nv = static_cast<std::size_t>(rig.vertexCount());
    std::vector<std::pair<int, int>> edges;
    for (const Eigen::Vector3i& t : rig.triangles()) {
        for (int k = 0; k < 3; ++k) {
            const int a = t[k];
            const int b = t[(k + 1) % 3];
            edges.emplace_back(std::min(a, b), std::max(a, b));
        }
    }
    std::sort(edges.begin(), edges.end());
    std::vector<char> boundary(nv, 0);
    for (std::size_t i = 0; i < edges.size();) {
        std::size_t j = i;
        while (j < edges.size() && edges[j] == edges[i]) ++j;
        if (j - i == 1) boundary[edges[i].first] = boundary[edges[i].second] = 1;
        i = j;
    }
    for (int side = 0; side < 2; ++side) {
        const int blink = eye_targets[static_cast<std::size_t>(side) * 7];
        opening_verts[side].clear();
        opening[side] = ball[side] = Eigen::Vector3f::Zero();
        if (blink < 0) continue;
        std::vector<int> moved;
        for (std::size_t v = 0; v < nv; ++v) {
            if (rig.delta(blink)[v].norm() > 0.001F) moved.push_back(static_cast<int>(v));
        }
        for (const int v : moved) {
            if (boundary[static_cast<std::size_t>(v)] != 0) opening_verts[side].push_back(v);
        }
        if (opening_verts[side].size() < 6) opening_verts[side] = moved;
        Eigen::Vector3f c = Eigen::Vector3f::Zero();
        for (const int v : opening_verts[side]) c += rig.neutral()[static_cast<std::size_t>(v)];
        if (!opening_verts[side].empty()) c /= static_cast<float>(opening_verts[side].size());
        opening[side] = c;
        ball[side] = c - Eigen::Vector3f(0.0F, 0.0F, kEyeBehind);
    }
    // The lid margins for the lashes: the opening's boundary edges; a vertex the blink moves
    // down by more than 2.5 mm is the upper lid's (its weight: that motion over the largest).
    std::vector<synth::RigRenderer::LashEdge> lash;
    for (int side = 0; side < 2; ++side) {
        const int blink = eye_targets[static_cast<std::size_t>(side) * 7];
        if (blink < 0 || opening_verts[side].empty()) continue;
        std::vector<char> in(nv, 0);
        float most = 1e-6F;
        for (const int v : opening_verts[side]) {
            in[static_cast<std::size_t>(v)] = 1;
            most = std::max(most, -rig.delta(blink)[static_cast<std::size_t>(v)].y());
        }
        const auto weight = [&](int v) {
            return std::clamp(-rig.delta(blink)[static_cast<std::size_t>(v)].y() / most, 0.0F, 1.0F);
        };
        const auto upper = [&](int v) {
            return rig.delta(blink)[static_cast<std::size_t>(v)].y() < -0.0025F;
        };
        for (std::size_t i = 0; i < edges.size();) {
            std::size_t j = i;
            while (j < edges.size() && edges[j] == edges[i]) ++j;
            const auto [a, b] = edges[i];
            if (j - i == 1 && in[static_cast<std::size_t>(a)] != 0 &&
                in[static_cast<std::size_t>(b)] != 0) {
                const bool up = upper(a) && upper(b);
                lash.push_back({a, b, up ? weight(a) : 1.0F, up ? weight(b) : 1.0F, up});
            }
            i = j;
        }
    }
    lash_edges = std::move(lash);
}

// Each [[eye]]'s window: centred on its opening's projection at rest, 1.5 x the opening's
// projected size (even), at least the given size; offset from the anchors' (re-projected) mean.
void RigSession::Impl::eyeWindows() {
    for (EyeDef& e : layout.eyes) {
        const int side = e.side == EyeSide::Left ? 0 : 1;
        if (opening_verts[side].empty() || e.anchors.empty()) continue;
        float x0 = kInfF, x1 = -kInfF, y0 = kInfF, y1 = -kInfF;
        for (const int v : opening_verts[side]) {
            const Vec2 p = camera.projectWorld(rig.neutral()[static_cast<std::size_t>(v)]);
            x0 = std::min(x0, p.x);
            x1 = std::max(x1, p.x);
            y0 = std::min(y0, p.y);
            y1 = std::max(y1, p.y);
        }
        const Vec2 c = camera.projectWorld(opening[side]);
        Vec2 mean{0.0F, 0.0F};
        for (const int a : e.anchors) mean = mean + layout.markers[static_cast<std::size_t>(a)].at;
        mean = (1.0F / static_cast<float>(e.anchors.size())) * mean;
        e.offset = {std::round((c.x - mean.x) * 10.0F) / 10.0F,
                    std::round((c.y - mean.y) * 10.0F) / 10.0F};
        const auto even = [](float v) { return 2 * static_cast<int>(std::ceil(v / 2.0F)); };
        e.window_w = std::max(e.window_w, even(1.5F * (x1 - x0)));
        e.window_h = std::max(e.window_h, even(1.5F * (y1 - y0)));
    }
}

// Appends a frame's eyes, driving the row's eye targets with the state's channels.
void RigSession::Impl::pushEyes(std::span<float> row, const synth::EyePair& state) {
    const EyeChannels ch = synth::eyeChannels(state);
    for (std::size_t c = 0; c < ch.size(); ++c) {
        if (eye_targets[c] >= 0) row[static_cast<std::size_t>(eye_targets[c])] = ch[c];
    }
    eye_state.push_back(state);
    eye_ch.push_back(ch);
}

// Appends a recorded frame's eyes: the channels are its weights, the gaze from them.
void RigSession::Impl::pushRecordedEyes(std::span<const float> row) {
    EyeChannels ch{};
    for (std::size_t c = 0; c < ch.size(); ++c) {
        ch[c] = eye_targets[c] >= 0
                    ? std::clamp(row[static_cast<std::size_t>(eye_targets[c])], 0.0F, 1.0F)
                    : 0.0F;
    }
    synth::EyePair p;
    for (int side = 0; side < 2; ++side) {
        const float* c = &ch[static_cast<std::size_t>(side) * 7];
        synth::EyeState& e = p.eye[side];
        e.blink = c[0];
        // Left: out is toward +x; right: in is toward +x (the nose is at x = 0).
        e.yaw = (side == 0 ? c[3] - c[2] : c[2] - c[3]) * synth::kLookFullScale;
        e.pitch = (c[4] - c[1]) * synth::kLookFullScale;
        e.squint = c[5];
        e.wide = c[6];
    }
    eye_state.push_back(p);
    eye_ch.push_back(ch);
}

Vec2 RigSession::Impl::pupilAt(int side, const synth::EyeState& e, double t) const {
    const Eigen::Vector3f front =
        ball[static_cast<std::size_t>(side)] + kEyeRadius * synth::gazeDirection(e.yaw, e.pitch);
    return cameraAt(t).projectWorld(front);
}

synth::EyePair RigSession::Impl::eyesAt(double pos) const {
    pos = std::clamp(pos, 0.0, static_cast<double>(schedule.total_frames - 1));
    const auto lo = static_cast<std::size_t>(std::floor(pos));
    const std::size_t hi = std::min(lo + 1, static_cast<std::size_t>(schedule.total_frames - 1));
    const auto a = static_cast<float>(pos - static_cast<double>(lo));
    synth::EyePair out = eye_state[lo];
    for (int s = 0; s < 2; ++s) {
        const synth::EyeState& b = eye_state[hi].eye[s];
        synth::EyeState& e = out.eye[s];
        e.yaw += a * (b.yaw - e.yaw);
        e.pitch += a * (b.pitch - e.pitch);
        e.blink += a * (b.blink - e.blink);
        e.squint += a * (b.squint - e.squint);
        e.wide += a * (b.wide - e.wide);
    }
    return out;
}

// A pose that hides a dot cannot be calibrated (calibrate averages every marker over the
// hold): fully rolled lips hide the lip dots. Such a group is held at the largest weight, in
// steps of 0.1, at which every dot seen at rest is still seen; its blendshapes' truth is then
// the rig weight / that amplitude (capped at 1), the unit the calibrated basis has.
void RigSession::Impl::chooseAmplitudes() {
    const auto nt = static_cast<std::size_t>(rig.targetCount());
    std::vector<float> w(nt, 0.0F);
    std::vector<std::uint8_t> rest(layout.markers.size());
    std::vector<std::uint8_t> seen(layout.markers.size());
    rig.deform(w, verts);
    renderer->visibility(camera, verts, rest);
    for (std::size_t g = 0; g < layout.groups.size(); ++g) {
        float a = 1.0F;
        for (; a > 0.25F; a -= 0.1F) {
            std::fill(w.begin(), w.end(), 0.0F);
            for (std::size_t j = 0; j < layout.blendshapes.size(); ++j) {
                if (layout.blendshapes[j].group == static_cast<int>(g))
                    w[static_cast<std::size_t>(targets[j])] = a;
            }
            rig.deform(w, verts);
            renderer->visibility(camera, verts, seen);
            bool all = true;
            for (std::size_t m = 0; m < seen.size(); ++m)
                all = all && (seen[m] != 0 || rest[m] == 0);
            if (all) break;
        }
        amplitude.push_back(std::round(std::max(a, 0.3F) * 10.0F) / 10.0F);
    }
}

int RigSession::Impl::targetOf(const char* name) const {
    const int k = rig.targetIndex(name);
    if (k < 0) throw Error(std::string("rig synth: the rig has no morph target ") + name);
    return k;
}

void RigSession::Impl::buildLayout(const Layout& l) {
    check(!l.markers.empty(), "the layout has no markers");
    layout = l;
    for (MarkerDef& m : layout.markers) {
        const auto all = synth::rigDots();
        const auto it = std::find_if(all.begin(), all.end(),
                                     [&](const synth::RigDot& d) { return m.name == d.marker; });
        if (it == all.end()) {
            throw Error("rig synth: marker \"" + m.name +
                        "\" has no dot on the rig (the rig's dots "
                        "carry the default layout's marker names; docs/SYNTH.md lists them)");
        }
        dots.push_back(it->vertex);
        std::vector<Eigen::Vector2i> fan;
        for (const Eigen::Vector3i& t : rig.triangles()) {
            for (int k = 0; k < 3; ++k) {
                if (t[k] == it->vertex) fan.emplace_back(t[(k + 1) % 3], t[(k + 2) % 3]);
            }
        }
        fans.push_back(std::move(fan));
    }
    const std::vector<float> neutral(static_cast<std::size_t>(rig.targetCount()), 0.0F);
    for (std::size_t i = 0; i < layout.markers.size(); ++i) {
        const Vec2 p = camera.projectWorld(dotAt(static_cast<int>(i), neutral));
        layout.markers[i].at = {std::round(p.x * 10.0F) / 10.0F, std::round(p.y * 10.0F) / 10.0F};
    }
    eyeWindows();
    for (const BlendshapeDef& b : layout.blendshapes) {
        const int k = rig.targetIndex(b.name);
        if (k < 0)
            throw Error("rig synth: blendshape \"" + b.name +
                        "\" is not a morph target of the rig "
                        "(use ARKit names)");
        targets.push_back(k);
    }
    // Influences of groups with several blendshapes: each target's own image motion, shared.
    for (std::size_t g = 0; g < layout.groups.size(); ++g) {
        std::vector<int> members;
        for (std::size_t j = 0; j < layout.blendshapes.size(); ++j) {
            if (layout.blendshapes[j].group == static_cast<int>(g))
                members.push_back(static_cast<int>(j));
        }
        if (members.size() < 2) continue;
        const std::vector<int> region = layout.regionMarkers(layout.groups[g].region);
        for (const int j : members) {
            std::fill(layout.blendshapes[j].influence.begin(),
                      layout.blendshapes[j].influence.end(), 0.0F);
        }
        for (const int m : region) {
            const auto v = static_cast<std::size_t>(dots[m]);
            const Eigen::Vector3f& p0 = rig.neutral()[v];
            const Vec2 r = camera.projectWorld(p0);
            std::vector<float> mag;
            float sum = 0.0F;
            for (const int j : members) {
                const Vec2 q = camera.projectWorld(p0 + rig.delta(targets[j])[v]);
                mag.push_back(std::hypot(q.x - r.x, q.y - r.y));
                sum += mag.back();
            }
            if (sum < 0.25F) continue;  // the pose does not move this dot
            for (std::size_t i = 0; i < members.size(); ++i) {
                layout.blendshapes[members[i]].influence[m] =
                    std::round(100.0F * mag[i] / sum) / 100.0F;
            }
        }
    }
}

void RigSession::Impl::buildCalibration() {
    const int r = o.ramp_frames;
    const int h = o.hold_frames;
    const auto nt = static_cast<std::size_t>(rig.targetCount());
    schedule.rest = holdRange(0, o.rest_frames);
    int start = o.rest_frames;
    rig_w.assign(static_cast<std::size_t>(o.rest_frames) * nt, 0.0F);
    eye_state.assign(static_cast<std::size_t>(o.rest_frames), synth::EyePair{});
    eye_ch.assign(static_cast<std::size_t>(o.rest_frames), EyeChannels{});
    for (std::size_t g = 0; g < layout.groups.size(); ++g) {
        schedule.groups.push_back(holdRange(start + r, h));
        for (int k = 0; k < 2 * r + h; ++k) {
            double w = 1.0;
            if (k < r) w = smoothstep(static_cast<double>(k + 1) / (r + 1));
            if (k >= r + h) w = smoothstep(1.0 - static_cast<double>(k - r - h + 1) / (r + 1));
            std::vector<float> row(nt, 0.0F);
            for (std::size_t j = 0; j < layout.blendshapes.size(); ++j) {
                if (layout.blendshapes[j].group == static_cast<int>(g)) {
                    row[static_cast<std::size_t>(targets[j])] =
                        static_cast<float>(w) * amplitude[g];
                }
            }
            rig_w.insert(rig_w.end(), row.begin(), row.end());
            eye_state.emplace_back();
            eye_ch.emplace_back();
        }
        start += 2 * r + h;
    }
    // The eye steps: from open eyes looking ahead to the target and back.
    const int steps = o.eyes && o.eye_calibration && !layout.eyes.empty() ? 7 : 0;
    for (int k = 0; k < steps; ++k) {
        const synth::EyeState target =
            synth::eyeStepTarget(k, o.look_side_deg, o.look_up_deg, o.look_down_deg);
        schedule.eye_steps.push_back(holdRange(start + r, h));
        for (int i = 0; i < 2 * r + h; ++i) {
            double w = 1.0;
            if (i < r) w = smoothstep(static_cast<double>(i + 1) / (r + 1));
            if (i >= r + h) w = smoothstep(1.0 - static_cast<double>(i - r - h + 1) / (r + 1));
            const auto a = static_cast<float>(w);
            synth::EyePair p;
            for (synth::EyeState& e : p.eye) {
                e.yaw = a * target.yaw;
                e.pitch = a * target.pitch;
                e.blink = a * target.blink;
                e.squint = a * target.squint;
                e.wide = a * target.wide;
            }
            std::vector<float> row(nt, 0.0F);
            pushEyes(row, p);
            rig_w.insert(rig_w.end(), row.begin(), row.end());
        }
        start += 2 * r + h;
    }
    schedule.performance_start = start;
}

void RigSession::Impl::buildPerformance() {
    const auto nt = static_cast<std::size_t>(rig.targetCount());
    std::vector<float> row(nt);
    synth::Rng rng(synth::mix64(o.seed ^ 0xFA57ULL));
    if (o.performance == RigPerformanceKind::Recorded) {
        const auto perf = synth::RigPerformance::load(o.rig_dir + "/performance.csv", rig);
        const double seconds =
            o.performance_seconds > 0.0 ? o.performance_seconds
                                        : (perf.duration() - o.performance_from_s) / o.speed;
        const int n = static_cast<int>(std::floor(seconds * o.fps)) + 1;
        for (int f = 0; f < n; ++f) {
            const double t = f / o.fps;
            perf.sample(std::fmod(o.performance_from_s + t * o.speed, perf.duration() + 1e-9), row);
            const auto fade = static_cast<float>(smoothstep(t / kFadeInSeconds));
            for (float& w : row) w *= fade;
            pushRecordedEyes(row);
            rig_w.insert(rig_w.end(), row.begin(), row.end());
        }
        // Blinks: runs where either eye's eyeBlink is 0.5 or more.
        const int first = schedule.performance_start;
        for (int f = first; f < static_cast<int>(eye_ch.size()); ++f) {
            const EyeChannels& c = eye_ch[static_cast<std::size_t>(f)];
            const float b = std::max(c[0], c[7]);
            if (b < 0.5F) continue;
            if (blinks.empty() || blinks.back().last != f - 1) blinks.push_back({f, f, 0.0F});
            blinks.back().last = f;
            blinks.back().peak = std::max(blinks.back().peak, b);
        }
    } else {
        // Generated, in performance time (scaled by speed).
        const double seconds =
            o.performance_seconds > 0.0 ? o.performance_seconds : kGeneratedSeconds / o.speed;
        const double span = seconds * o.speed;
        std::vector<Pulse> pulses;
        const int jaw = targetOf("jawOpen");
        if (o.performance == RigPerformanceKind::Fast) {
            // Jaw drops in 4-6 frames at 60 fps (the lower lip moves 30-40 px a frame at the
            // default framing), held briefly, closing a little slower; mouth shapes in between.
            const int shapes[] = {targetOf("mouthFunnel"),    targetOf("mouthPucker"),
                                  targetOf("mouthSmile_L"),   targetOf("mouthSmile_R"),
                                  targetOf("mouthRollLower"), targetOf("mouthLeft"),
                                  targetOf("mouthRight"),     targetOf("cheekPuff")};
            double t = 0.4;
            while (t < span - 0.5) {
                const double rise = rng.uniform(0.065, 0.10);
                pulses.push_back({jaw, t, rise, rng.uniform(0.05, 0.2), rng.uniform(0.09, 0.16),
                                  rng.uniform(0.6, 0.95)});
                const double mid = t + rng.uniform(0.4, 0.6);
                pulses.push_back({shapes[rng.next() % std::size(shapes)], mid,
                                  rng.uniform(0.08, 0.15), rng.uniform(0.05, 0.2),
                                  rng.uniform(0.1, 0.2), rng.uniform(0.4, 0.9)});
                t += rng.uniform(0.8, 1.3);
            }
        } else {
            // Speech: syllables at ~4.5 Hz, each a viseme (open, oo, ee, m/b/p, f/v, oh), in
            // utterances of 1.5-3.5 s with pauses.
            struct Viseme {
                const char* names[3];
                double amount[3];
            };
            const Viseme visemes[] = {
                {{"jawOpen", "mouthLowerDown_L", "mouthLowerDown_R"}, {0.42, 0.25, 0.25}},
                {{"mouthFunnel", "mouthPucker", "jawOpen"}, {0.6, 0.35, 0.15}},
                {{"mouthStretch_L", "mouthStretch_R", "jawOpen"}, {0.45, 0.45, 0.12}},
                {{"mouthPress_L", "mouthPress_R", "mouthRollLower"}, {0.5, 0.5, 0.25}},
                {{"mouthRollLower", "mouthUpperUp_L", "mouthUpperUp_R"}, {0.5, 0.3, 0.3}},
                {{"jawOpen", "mouthFunnel", "mouthSmile_L"}, {0.3, 0.4, 0.1}},
            };
            double t = 0.3;
            while (t < span - 0.5) {
                const double end = std::min(span - 0.3, t + rng.uniform(1.5, 3.5));
                while (t < end) {
                    const double len = rng.uniform(0.17, 0.28);
                    const Viseme& v = visemes[rng.next() % std::size(visemes)];
                    const double gain = rng.uniform(0.7, 1.1);
                    for (int k = 0; k < 3; ++k) {
                        pulses.push_back({targetOf(v.names[k]), t, 0.45 * len, 0.1 * len,
                                          0.45 * len, gain * v.amount[k]});
                    }
                    t += 0.8 * len;  // syllables overlap a little (coarticulation)
                }
                t += rng.uniform(0.3, 1.0);
            }
        }
        const int n = static_cast<int>(std::floor(seconds * o.fps)) + 1;
        const synth::EyeTimeline eyes = synth::generateEyeMotion(n, o.fps, o.seed);
        for (int f = 0; f < n; ++f) {
            const double t = f / o.fps * o.speed;
            std::fill(row.begin(), row.end(), 0.0F);
            for (const Pulse& p : pulses) {
                auto& w = row[static_cast<std::size_t>(p.target)];
                w = std::min(1.0F, w + static_cast<float>(p.at(t)));
            }
            pushEyes(row, eyes.frames[static_cast<std::size_t>(f)]);
            rig_w.insert(rig_w.end(), row.begin(), row.end());
        }
        for (synth::BlinkEvent b : eyes.blinks) {
            b.first += schedule.performance_start;
            b.last += schedule.performance_start;
            blinks.push_back(b);
        }
    }
    if (!o.all_targets) {
        std::vector<char> used(nt, 0);
        for (const int k : targets) used[static_cast<std::size_t>(k)] = 1;
        for (const int k : eye_targets) {  // the eyes always move (their truth is apart)
            if (k >= 0) used[static_cast<std::size_t>(k)] = 1;
        }
        for (std::size_t i = static_cast<std::size_t>(schedule.performance_start) * nt;
             i < rig_w.size(); ++i) {
            if (used[i % nt] == 0) rig_w[i] = 0.0F;
        }
    }
    schedule.total_frames = static_cast<int>(rig_w.size() / nt);
}

RigCamera RigSession::Impl::cameraAt(double t) const {
    RigCamera c = camera;
    // Slow helmet slip: periods of 14-25 s.
    c.slip_dx = o.slip_px * std::sin(kTwoPi * t / 17.0 + phases[0]);
    c.slip_dy = o.slip_px * std::sin(kTwoPi * t / 23.0 + phases[1]);
    c.slip_deg = o.slip_deg * std::sin(kTwoPi * t / 14.0 + phases[2]);
    return c;
}

void RigSession::Impl::weightsAt(double pos, std::span<float> out) const {
    const auto nt = static_cast<std::size_t>(rig.targetCount());
    pos = std::clamp(pos, 0.0, static_cast<double>(schedule.total_frames - 1));
    const auto lo = static_cast<std::size_t>(std::floor(pos));
    const std::size_t hi = std::min(lo + 1, static_cast<std::size_t>(schedule.total_frames - 1));
    const auto a = static_cast<float>(pos - static_cast<double>(lo));
    for (std::size_t k = 0; k < nt; ++k)
        out[k] = (1.0F - a) * rig_w[lo * nt + k] + a * rig_w[hi * nt + k];
}

Eigen::Vector3f RigSession::Impl::vertexAt(int vertex, std::span<const float> w) const {
    const auto v = static_cast<std::size_t>(vertex);
    Eigen::Vector3f p = rig.neutral()[v];
    for (int k = 0; k < rig.targetCount(); ++k) {
        if (w[static_cast<std::size_t>(k)] != 0.0F)
            p += w[static_cast<std::size_t>(k)] * rig.delta(k)[v];
    }
    return p;
}

// The centre of the paint, in 3-D: the dot is the mesh surface within its radius of the dot's
// vertex, i.e. a circular sector on each triangle around the vertex. On a faceted mesh those
// sectors bend away from the vertex like a shallow cone, so their centroid sits a little
// behind it, and its projection is where the painted ellipse's centroid is (up to 1 px from
// the vertex's projection on the sides of the nose). That is the truth a tracker is held to.
Eigen::Vector3f RigSession::Impl::dotAt(int marker, std::span<const float> w) const {
    const auto m = static_cast<std::size_t>(marker);
    const Eigen::Vector3f p = vertexAt(dots[m], w);
    const auto r = static_cast<float>(o.dot_diameter_mm / 2000.0);
    Eigen::Vector3f sum = Eigen::Vector3f::Zero();
    float area = 0.0F;
    for (const Eigen::Vector2i& f : fans[m]) {
        const Eigen::Vector3f e1 = (vertexAt(f[0], w) - p).normalized();
        const Eigen::Vector3f e2 = (vertexAt(f[1], w) - p).normalized();
        const float angle = std::acos(std::clamp(e1.dot(e2), -1.0F, 1.0F));
        if (!(angle > 1e-4F)) continue;
        const float a = 0.5F * angle * r * r;
        const float from_apex = 4.0F * r * std::sin(angle / 2.0F) / (3.0F * angle);
        sum += a * from_apex * (e1 + e2).normalized();
        area += a;
    }
    return area > 0.0F ? Eigen::Vector3f(p + sum / area) : p;
}

RigSession::RigSession(const Layout& layout, const RigSynthOptions& options)
    : impl_(std::make_unique<Impl>(layout, options)) {}

RigSession::~RigSession() = default;

const RigSynthOptions& RigSession::options() const {
    return impl_->o;
}
const SynthSchedule& RigSession::schedule() const {
    return impl_->schedule;
}
int RigSession::frameCount() const {
    return impl_->schedule.total_frames;
}
const Layout& RigSession::layout() const {
    return impl_->layout;
}
std::span<const int> RigSession::dotVertices() const {
    return impl_->dots;
}
std::span<const float> RigSession::calibrationAmplitudes() const {
    return impl_->amplitude;
}

std::array<double, 3> RigSession::intrinsics() const {
    return {impl_->camera.fx(), impl_->camera.cx(), impl_->camera.cy()};
}

void RigSession::truncate(int total) {
    check(total >= impl_->schedule.performance_start && total <= frameCount(),
          "truncate: " + std::to_string(total) + " frames is outside the session");
    impl_->rig_w.resize(static_cast<std::size_t>(total) *
                        static_cast<std::size_t>(impl_->rig.targetCount()));
    impl_->schedule.total_frames = total;
    impl_->eye_state.resize(static_cast<std::size_t>(total));
    impl_->eye_ch.resize(static_cast<std::size_t>(total));
    auto& b = impl_->blinks;
    std::erase_if(b, [&](const synth::BlinkEvent& e) { return e.first >= total; });
    for (synth::BlinkEvent& e : b) e.last = std::min(e.last, total - 1);
}

const synth::EyePair& RigSession::eyes(int frame) const {
    check(frame >= 0 && frame < frameCount(), "eyes: frame " + std::to_string(frame) + " out of range");
    return impl_->eye_state[static_cast<std::size_t>(frame)];
}

std::array<float, synth::kEyeChannelCount> RigSession::eyeChannels(int frame) const {
    check(frame >= 0 && frame < frameCount(),
          "eye channels: frame " + std::to_string(frame) + " out of range");
    return impl_->eye_ch[static_cast<std::size_t>(frame)];
}

synth::EyeTruth RigSession::eyeTruth(int frame, synth::EyeSide side) const {
    const Impl& m = *impl_;
    const synth::EyeState& e = eyes(frame)[side];
    const auto s = static_cast<std::size_t>(side);
    synth::EyeTruth t;
    t.pupil = m.pupilAt(static_cast<int>(s), e, frame / m.o.fps);
    const auto f = static_cast<std::size_t>(frame);
    t.upper_lid = f < m.lids.size() ? m.lids[f][2 * s] : std::numeric_limits<float>::quiet_NaN();
    t.lower_lid = f < m.lids.size() ? m.lids[f][2 * s + 1] : std::numeric_limits<float>::quiet_NaN();
    t.upper_lash = std::numeric_limits<float>::quiet_NaN();
    return t;
}

const std::vector<synth::BlinkEvent>& RigSession::blinks() const {
    return impl_->blinks;
}

std::span<const float> RigSession::rigWeights(int frame) const {
    check(frame >= 0 && frame < frameCount(), "frame " + std::to_string(frame) + " out of range");
    const auto nt = static_cast<std::size_t>(impl_->rig.targetCount());
    return {&impl_->rig_w[static_cast<std::size_t>(frame) * nt], nt};
}

void RigSession::truth(int frame, std::span<float> weights, std::span<Vec2> markers) const {
    const Impl& m = *impl_;
    check(
        weights.size() >= m.layout.blendshapes.size() && markers.size() >= m.layout.markers.size(),
        "truth: buffers too small");
    const std::span<const float> w = rigWeights(frame);
    for (std::size_t j = 0; j < m.targets.size(); ++j) {
        const float a = m.amplitude[static_cast<std::size_t>(m.layout.blendshapes[j].group)];
        weights[j] = std::min(1.0F, w[static_cast<std::size_t>(m.targets[j])] / a);
    }
    const RigCamera cam = m.cameraAt(frame / m.o.fps);
    for (std::size_t i = 0; i < m.layout.markers.size(); ++i) {
        markers[i] = cam.projectWorld(m.dotAt(static_cast<int>(i), w));
    }
}

void RigSession::project(std::span<const float> rig_weights, std::span<Vec2> markers) const {
    for (std::size_t i = 0; i < impl_->layout.markers.size(); ++i) {
        markers[i] = impl_->camera.projectWorld(impl_->dotAt(static_cast<int>(i), rig_weights));
    }
}

void RigSession::render(int frame, std::span<std::uint8_t> dst, std::span<std::uint8_t> visible) {
    Impl& m = *impl_;
    check(frame >= 0 && frame < frameCount(), "frame " + std::to_string(frame) + " out of range");
    check(visible.empty() || visible.size() >= m.layout.markers.size(),
          "visibility buffer too small");
    std::fill(m.rgb.begin(), m.rgb.end(), 0.0F);
    const int samples = m.o.exposure > 0.0 ? m.o.blur_samples : 1;
    std::vector<float> w(static_cast<std::size_t>(m.rig.targetCount()));
    for (int s = 0; s < samples; ++s) {
        const double pos = frame + m.o.exposure * ((s + 0.5) / samples - 0.5);
        m.weightsAt(pos, w);
        m.rig.deform(w, m.verts);
        if (m.o.eyes) {
            const synth::EyePair e = m.eyesAt(pos);
            std::array<synth::RigEyeball, 2> balls;
            for (int side = 0; side < 2; ++side) {
                balls[side].centre = m.ball[side];
                balls[side].radius = kEyeRadius;
                balls[side].gaze = synth::gazeDirection(e.eye[side].yaw, e.eye[side].pitch);
            }
            m.renderer->setEyes(balls);
        }
        const bool middle = s == samples / 2;
        m.renderer->accumulate(m.cameraAt(pos / m.o.fps), m.verts,
                               1.0F / static_cast<float>(samples), m.rgb,
                               middle ? visible : std::span<std::uint8_t>());
        if (middle && m.o.eyes) {
            // The lids as rendered: the rows of the ball in the pupil's column.
            const synth::EyePair e = m.eyesAt(pos);
            constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
            std::array<float, 4> lids{kNaN, kNaN, kNaN, kNaN};
            for (int side = 0; side < 2; ++side) {
                const Vec2 p = m.pupilAt(side, e.eye[side], pos / m.o.fps);
                float up = 0.0F;
                float lo = 0.0F;
                if (m.renderer->ballRun(static_cast<int>(std::lround(p.x)),
                                        static_cast<int>(std::lround(p.y)), 40, up, lo)) {
                    lids[2 * side] = up;
                    lids[2 * side + 1] = lo;
                }
            }
            if (m.lids.size() < static_cast<std::size_t>(m.schedule.total_frames)) {
                m.lids.resize(static_cast<std::size_t>(m.schedule.total_frames),
                              {kNaN, kNaN, kNaN, kNaN});
            }
            m.lids[static_cast<std::size_t>(frame)] = lids;
        }
    }
    const double t = frame / m.o.fps;
    const auto gain =
        static_cast<float>(m.o.gain * (1.0 + m.o.drift * std::sin(kTwoPi * t / 9.0 + m.phases[3])));
    const auto wb =
        static_cast<float>(m.o.white_balance * std::sin(kTwoPi * t / 13.0 + m.phases[4]));
    m.renderer->toYuyv(m.rgb, gain, wb, static_cast<std::uint64_t>(frame), dst);
}

}  // namespace facebox
