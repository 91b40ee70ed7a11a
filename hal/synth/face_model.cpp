// Displacement fields of the synthetic face (see face_model.hpp).
//
// All anatomical fields are written in "reference" pixels: a 1280x720 helmet-camera frame with
// the face centred, mouth line at y = 545, mouth corners at x = 640 +- 100, brows at y ~ 220,
// chin at y ~ 652 (the default layout, config/facebox.toml). Other frame sizes map linearly.
// x grows to the image right, which is the subject's LEFT for a camera facing the actor.
#include "hal/synth/face_model.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "hal/synth/random.hpp"

namespace facebox::synth {
namespace {

constexpr float kRefWidth = 1280.0F;
constexpr float kRefHeight = 720.0F;
constexpr float kCx = 640.0F;       // face midline
constexpr float kMouthY = 545.0F;   // line between the lips
constexpr float kMouthHalf = 100.0F;
constexpr float kBrowY = 220.0F;
constexpr float kChinY = 652.0F;
// Below this displacement (ref px, over the region) a named field is useless for the layout
// at hand (e.g. jaw_open on markers that all sit above the mouth): fall back to a random one.
constexpr float kMinUsefulField = 2.0F;

float sq(float v) { return v * v; }

// A Gaussian "muscle pull": displacement d at c, falling off with distance (sigma).
Vec2 pull(Vec2 p, Vec2 c, Vec2 d, float sigma) {
    const float g = std::exp(-(sq(p.x - c.x) + sq(p.y - c.y)) / (2.0F * sq(sigma)));
    return g * d;
}

// The same pull on both sides of the face, mirrored: centre at kCx +- dx, x displacement
// pointing outwards for positive d.x.
Vec2 pullBoth(Vec2 p, float dx, float y, Vec2 d, float sigma) {
    return pull(p, {kCx + dx, y}, d, sigma) + pull(p, {kCx - dx, y}, {-d.x, d.y}, sigma);
}

// 1 inside the mouth ellipse (half axes ax, ay around the mouth centre), smoothly 0 outside.
float mouthZone(Vec2 p, float ax, float ay, float soft) {
    const float de = std::sqrt(sq((p.x - kCx) / ax) + sq((p.y - kMouthY) / ay));
    const float out = std::max(0.0F, de - 1.0F);
    return std::exp(-sq(out) / (2.0F * sq(soft)));
}

// Jaw rotation share of a point: 0 at (just above) the mouth line, 1 at the chin; the sqrt
// makes the lower lip follow the jaw more than linearly, as it sits on the mandible.
float jawShare(Vec2 p) {
    const float d = p.y - kMouthY + 12.0F;
    if (d <= 0.0F) return 0.0F;
    return std::sqrt(std::min(d / (kChinY - kMouthY + 12.0F), 1.2F));
}

// Near the jaw hinge (far out to the side) the jaw moves less.
float hingeFactor(Vec2 p) { return std::max(0.3F, 1.0F - 0.5F * sq((p.x - kCx) / 240.0F)); }

Vec2 browsUp(Vec2 p) {
    const float band = std::exp(-sq((p.y - kBrowY) / 40.0F) / 2.0F);
    const float outer = std::clamp((std::abs(p.x - kCx) - 60.0F) / 110.0F, 0.0F, 1.0F);
    const float forehead = 4.0F * std::clamp((200.0F - p.y) / 60.0F, 0.0F, 1.0F);
    return {0.0F, -(15.0F * band * (1.0F - 0.2F * outer) + forehead)};
}

Vec2 browsDown(Vec2 p) {
    // Corrugator: inner brows down and together; procerus: skin at the bridge down.
    const float band = std::exp(-sq((p.y - kBrowY) / 40.0F) / 2.0F);
    const float dx = p.x - kCx;
    const float inner = std::exp(-sq(dx / 85.0F) / 2.0F);
    const float toward = -std::clamp(dx / 40.0F, -1.0F, 1.0F) * 7.0F * band * inner;
    return Vec2{toward, band * (3.0F + 8.0F * inner)} + pull(p, {kCx, 285.0F}, {0.0F, 3.0F}, 30.0F);
}

Vec2 jawOpen(Vec2 p) {
    const float dy = p.y - kMouthY;
    if (dy <= -80.0F) return {};
    // Cheek skin above the mouth corners stretches a little; the lips above the line do not.
    const float cheek = std::clamp((std::abs(p.x - kCx) - 60.0F) / 40.0F, 0.0F, 1.0F);
    const float stretch = 3.5F * cheek * std::clamp((dy + 80.0F) / 68.0F, 0.0F, 1.0F);
    const float g = jawShare(p);
    const float down = (stretch + (40.0F - stretch) * g) * hingeFactor(p);
    return {-0.10F * (p.x - kCx) * g, down};  // the mouth narrows as it opens
}

Vec2 jawSide(Vec2 p, float sign) {
    // Left and right are exact opposites: the solver sees an opposing pair, which
    // non-negative least squares resolves (only one of them is ever needed).
    const float g = jawShare(p);
    return {sign * 16.0F * g * (1.0F - 0.3F * sq((p.x - kCx) / 240.0F)), 0.0F};
}

Vec2 smile(Vec2 p) {
    return pullBoth(p, kMouthHalf, kMouthY, {14.0F, -11.0F}, 40.0F) +   // zygomaticus
           pullBoth(p, 150.0F, 380.0F, {2.0F, -7.0F}, 55.0F) +         // cheeks rise
           pullBoth(p, 120.0F, 500.0F, {4.0F, -3.0F}, 35.0F);          // nasolabial folds
}

Vec2 frown(Vec2 p) {
    return pullBoth(p, kMouthHalf, kMouthY + 3.0F, {3.0F, 11.0F}, 35.0F) +
           pullBoth(p, 50.0F, 566.0F, {1.0F, 3.0F}, 25.0F);
}

Vec2 pucker(Vec2 p) {
    // The whole mouth shrinks towards its centre (corners ~30 px in), flat inside the mouth so
    // the spacing of the lip dots scales instead of collapsing near the corners. The cheeks are
    // drawn in (buccinator) and the chin pushes up (mentalis): in 2-D that is what tells a
    // pucker from a funnel, which the thesis found hard.
    const float f = mouthZone(p, kMouthHalf, 40.0F, 0.25F);
    return Vec2{-0.30F * (p.x - kCx) * f, -0.12F * (p.y - kMouthY) * f} +
           pullBoth(p, 150.0F, 515.0F, {-5.0F, 0.0F}, 40.0F) +
           pull(p, {kCx, 615.0F}, {0.0F, -6.0F}, 30.0F);
}

Vec2 funnel(Vec2 p) {
    // Lips open into an "O": corners in, upper lip up, lower lip down, the jaw slightly open.
    const float f = mouthZone(p, kMouthHalf, 40.0F, 0.25F);
    const float dy = p.y - kMouthY;
    const float open = std::clamp(dy / 8.0F, -1.0F, 1.0F) * (dy < 0.0F ? 7.0F : 9.0F);
    return Vec2{-0.18F * (p.x - kCx) * f, open * f * std::exp(-sq((p.x - kCx) / 80.0F) / 2.0F)} +
           Vec2{0.0F, 8.0F * jawShare(p)};
}

// Upper lip down by `upper`, lower lip up by `lower` (lips rolled in or pressed together).
Vec2 lipsTogether(Vec2 p, float upper, float lower) {
    const float dy = p.y - kMouthY;
    const float s = std::clamp(dy / 8.0F, -1.0F, 1.0F);
    const float band = std::exp(-sq(std::max(0.0F, std::abs(dy) - 28.0F)) / (2.0F * 64.0F));
    const float across = std::exp(-sq((p.x - kCx) / 65.0F) / 2.0F);
    return {0.0F, (s < 0.0F ? -s * upper : -s * lower) * band * across};
}

Vec2 mouthSide(Vec2 p, float sign) {
    return {sign * 14.0F * mouthZone(p, 110.0F, 45.0F, 0.35F), 0.0F};  // an opposing pair too
}

Vec2 lipsRoll(Vec2 p) {
    // Lips rolled in over the teeth also stretch the corners outwards.
    return lipsTogether(p, 6.0F, 7.0F) + pullBoth(p, kMouthHalf, kMouthY, {4.0F, 0.0F}, 25.0F);
}

Vec2 lipsPress(Vec2 p) {
    return lipsTogether(p, 3.0F, 4.0F) + pullBoth(p, kMouthHalf, kMouthY, {3.0F, 0.0F}, 25.0F);
}

Vec2 cheekPuff(Vec2 p) {
    return pullBoth(p, 150.0F, 515.0F, {12.0F, 2.0F}, 45.0F) +
           pullBoth(p, kMouthHalf, kMouthY, {-4.0F, 0.0F}, 25.0F);
}

Vec2 sneer(Vec2 p) {
    return pullBoth(p, 68.0F, 420.0F, {2.0F, -8.0F}, 28.0F) +  // nose wings up
           pullBoth(p, 85.0F, 465.0F, {1.0F, -6.0F}, 30.0F) +  // top of the folds
           pullBoth(p, 40.0F, 528.0F, {0.0F, -3.0F}, 25.0F);   // upper lip sides
}

Vec2 upperLipUp(Vec2 p) {
    return pullBoth(p, 40.0F, 528.0F, {0.0F, -8.0F}, 35.0F) +
           pullBoth(p, 85.0F, 465.0F, {0.0F, -3.0F}, 30.0F);
}

Vec2 lowerLipDown(Vec2 p) { return pullBoth(p, 40.0F, 566.0F, {0.0F, 9.0F}, 35.0F); }

Vec2 cheekSquint(Vec2 p) { return pullBoth(p, 150.0F, 375.0F, {1.0F, -8.0F}, 50.0F); }

Vec2 mouthStretch(Vec2 p) { return pullBoth(p, kMouthHalf, kMouthY, {8.0F, 6.0F}, 40.0F); }

Vec2 dimple(Vec2 p) { return pullBoth(p, kMouthHalf, kMouthY, {6.0F, -1.0F}, 30.0F); }

Vec2 chinRaise(Vec2 p) {
    return pull(p, {kCx, 625.0F}, {0.0F, -6.0F}, 50.0F) + lipsTogether(p, 0.0F, 3.0F);
}

struct NamedField {
    const char* name;
    Vec2 (*field)(Vec2);
};

const NamedField kFields[] = {
    {"brows_up", browsUp},
    {"brows_down", browsDown},
    {"jaw_open", jawOpen},
    {"jaw_left", [](Vec2 p) { return jawSide(p, 1.0F); }},    // subject's left = image +x
    {"jaw_right", [](Vec2 p) { return jawSide(p, -1.0F); }},
    {"smile", smile},
    {"frown", frown},
    {"pucker", pucker},
    {"funnel", funnel},
    {"mouth_left", [](Vec2 p) { return mouthSide(p, 1.0F); }},
    {"mouth_right", [](Vec2 p) { return mouthSide(p, -1.0F); }},
    {"lips_roll", lipsRoll},
    {"lips_press", lipsPress},
    {"cheek_puff", cheekPuff},
    {"sneer", sneer},
    {"nose_sneer", sneer},
    {"upper_lip_up", upperLipUp},
    {"lower_lip_down", lowerLipDown},
    {"cheek_squint", cheekSquint},
    {"mouth_stretch", mouthStretch},
    {"dimple", dimple},
    {"chin_raise", chinRaise},
};

Vec2 (*findField(std::string_view name))(Vec2) {
    for (const NamedField& f : kFields) {
        if (name == f.name) return f.field;
    }
    return nullptr;
}

// A smooth random field over the region: a few broad pulls plus a small common drift,
// scaled so the largest displacement is 8..15 ref px.
std::vector<Vec2> randomField(const std::vector<Vec2>& ref, const std::vector<int>& members,
                              std::uint64_t seed) {
    std::vector<Vec2> field(ref.size());
    if (members.empty()) return field;
    Rng rng(seed);
    struct Pull {
        Vec2 c, d;
        float sigma;
    };
    Pull pulls[3];
    for (Pull& pl : pulls) {
        const Vec2 at = ref[members[rng.next() % members.size()]];
        pl.c = at + Vec2{static_cast<float>(rng.uniform(-30, 30)),
                         static_cast<float>(rng.uniform(-30, 30))};
        const double angle = rng.uniform(0.0, 6.283185307179586);
        const double mag = rng.uniform(6.0, 15.0);
        pl.d = {static_cast<float>(mag * std::cos(angle)), static_cast<float>(mag * std::sin(angle))};
        pl.sigma = static_cast<float>(rng.uniform(40.0, 120.0));
    }
    const double drift_angle = rng.uniform(0.0, 6.283185307179586);
    const float drift = static_cast<float>(rng.uniform(1.5, 3.0));
    const Vec2 common{drift * static_cast<float>(std::cos(drift_angle)),
                      drift * static_cast<float>(std::sin(drift_angle))};
    float largest = 0.0F;
    for (const int m : members) {
        Vec2 d = common;
        for (const Pull& pl : pulls) d = d + pull(ref[m], pl.c, pl.d, pl.sigma);
        field[m] = d;
        largest = std::max(largest, std::hypot(d.x, d.y));
    }
    const float target = static_cast<float>(rng.uniform(8.0, 15.0));
    const float scale = largest > 0.0F ? target / largest : 0.0F;
    for (const int m : members) field[m] = scale * field[m];
    return field;
}

// Group g's field in reference pixels over all markers.
std::vector<Vec2> referenceField(const Layout& layout, const std::vector<Vec2>& ref, int g,
                                 std::uint64_t seed) {
    const std::vector<int> members = layout.regionMarkers(layout.groups[g].region);
    const auto named = findField(layout.groups[g].name);
    if (named != nullptr) {
        std::vector<Vec2> field(ref.size());
        float largest = 0.0F;
        for (const int m : members) {
            field[m] = named(ref[m]);
            largest = std::max(largest, std::hypot(field[m].x, field[m].y));
        }
        if (largest >= kMinUsefulField) return field;
    }
    return randomField(ref, members, hashName(layout.groups[g].name, seed));
}

}  // namespace

bool hasAnatomicalField(std::string_view group) { return findField(group) != nullptr; }

FaceModel::FaceModel(const Layout& layout, int width, int height, std::uint64_t seed) {
    const float sx = static_cast<float>(width) / kRefWidth;
    const float sy = static_cast<float>(height) / kRefHeight;
    std::vector<Vec2> ref;
    for (const MarkerDef& m : layout.markers) {
        rest_.push_back(m.at);
        ref.push_back({m.at.x / sx, m.at.y / sy});
    }
    for (std::size_t g = 0; g < layout.groups.size(); ++g) {
        std::vector<Vec2> field = referenceField(layout, ref, static_cast<int>(g), seed);
        for (Vec2& d : field) d = {d.x * sx, d.y * sy};
        fields_.push_back(std::move(field));
    }
    for (const BlendshapeDef& b : layout.blendshapes) {
        std::vector<Vec2> shape(rest_.size());
        for (std::size_t m = 0; m < rest_.size(); ++m) {
            const float influence = m < b.influence.size() ? b.influence[m] : 0.0F;
            shape[m] = influence * fields_[b.group][m];
        }
        shapes_.push_back(std::move(shape));
    }
}

void FaceModel::pose(std::span<const float> weights, std::span<Vec2> out) const {
    for (std::size_t m = 0; m < rest_.size(); ++m) out[m] = rest_[m];
    for (std::size_t j = 0; j < shapes_.size() && j < weights.size(); ++j) {
        const float w = weights[j];
        if (w == 0.0F) continue;
        for (std::size_t m = 0; m < rest_.size(); ++m) out[m] = out[m] + w * shapes_[j][m];
    }
}

}  // namespace facebox::synth
