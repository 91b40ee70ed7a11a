// Tests of the shipped default layout (config/facebox.toml): its shape (about 40 markers, two
// regions, ARKit names, influences that split poses exactly), and the property the whole
// colour interleaving exists for: at every calibration pose and every performance frame of
// the synthetic face, no marker's search window, centred on its true position, holds a dot of
// the same colour (thesis appendix A, Figure 5 right); and no dot leaves the frame.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <set>
#include <string>
#include <vector>

#include "firmware-app/config/config.hpp"
#include "firmware-app/config/default_config.hpp"
#include "firmware-app/cli/layout_svg.hpp"
#include "hal/synth/face_model.hpp"
#include "hal/synth/session.hpp"

namespace facebox {
namespace {

const char* const kArkitNames[52] = {
    "eyeBlinkLeft", "eyeLookDownLeft", "eyeLookInLeft", "eyeLookOutLeft", "eyeLookUpLeft",
    "eyeSquintLeft", "eyeWideLeft", "eyeBlinkRight", "eyeLookDownRight", "eyeLookInRight",
    "eyeLookOutRight", "eyeLookUpRight", "eyeSquintRight", "eyeWideRight", "jawForward",
    "jawLeft", "jawRight", "jawOpen", "mouthClose", "mouthFunnel", "mouthPucker", "mouthLeft",
    "mouthRight", "mouthSmileLeft", "mouthSmileRight", "mouthFrownLeft", "mouthFrownRight",
    "mouthDimpleLeft", "mouthDimpleRight", "mouthStretchLeft", "mouthStretchRight",
    "mouthRollLower", "mouthRollUpper", "mouthShrugLower", "mouthShrugUpper", "mouthPressLeft",
    "mouthPressRight", "mouthLowerDownLeft", "mouthLowerDownRight", "mouthUpperUpLeft",
    "mouthUpperUpRight", "browDownLeft", "browDownRight", "browInnerUp", "browOuterUpLeft",
    "browOuterUpRight", "cheekPuff", "cheekSquintLeft", "cheekSquintRight", "noseSneerLeft",
    "noseSneerRight", "tongueOut"};

const Config& shipped() {
    static const Config config = loadConfig(FACEBOX_SOURCE_DIR "/config/facebox.toml");
    return config;
}

// The synthetic session of the shipped layout with a long performance (truth only is used).
const SynthSession& session() {
    static const SynthSession s = [] {
        SynthOptions o;
        o.performance_frames = 1800;
        return SynthSession(shipped().layout, o);
    }();
    return s;
}

TEST(DefaultLayout, HasAboutFortyMarkersInTwoRegionsBothColours) {
    const Layout& l = shipped().layout;
    EXPECT_GE(l.markers.size(), 36U);
    EXPECT_LE(l.markers.size(), 44U);
    ASSERT_EQ(l.regions.size(), 2U);
    EXPECT_NE(std::find(l.regions.begin(), l.regions.end(), "upper"), l.regions.end());
    EXPECT_NE(std::find(l.regions.begin(), l.regions.end(), "lower"), l.regions.end());
    for (int r = 0; r < 2; ++r) {
        int blue = 0, green = 0;
        for (const int m : l.regionMarkers(r)) (l.markers[m].color == MarkerColor::Blue ? blue : green)++;
        EXPECT_GT(blue, 0) << l.regions[r];
        EXPECT_GT(green, 0) << l.regions[r];
    }
    EXPECT_GE(l.groups.size(), 12U);
    EXPECT_GE(l.blendshapes.size(), 18U);
    EXPECT_EQ(shipped().camera.width, 1280);
    EXPECT_EQ(shipped().camera.height, 720);
    EXPECT_EQ(shipped().camera.source, "demo:");
}

TEST(DefaultLayout, BlendshapesHaveArkitNames) {
    const std::set<std::string> arkit(std::begin(kArkitNames), std::end(kArkitNames));
    for (const BlendshapeDef& b : shipped().layout.blendshapes) {
        EXPECT_TRUE(arkit.count(b.name) == 1) << b.name << " is not an ARKit name";
    }
}

TEST(DefaultLayout, InfluencesOfAGroupSumToOnePerMarker) {
    const Layout& l = shipped().layout;
    for (std::size_t g = 0; g < l.groups.size(); ++g) {
        for (std::size_t m = 0; m < l.markers.size(); ++m) {
            float sum = 0.0F;
            bool any = false;
            for (const BlendshapeDef& b : l.blendshapes) {
                if (b.group != static_cast<int>(g)) continue;
                sum += b.influence[m];
                any = any || b.influence[m] != 0.0F;
            }
            if (any) {
                EXPECT_NEAR(sum, 1.0F, 1e-6F) << l.groups[g].name << " / " << l.markers[m].name;
            }
        }
    }
}

TEST(DefaultLayout, EveryGroupHasAnAnatomicalField) {
    for (const GroupDef& g : shipped().layout.groups) {
        EXPECT_TRUE(synth::hasAnatomicalField(g.name)) << g.name;
    }
}

// The smallest gap, over a frame, between a search window (centred on its marker's true
// position) and the dot of another marker of the same colour; negative = the dot is inside.
struct Clash {
    float slack = 1e9F;
    std::string what;
};

void checkFrame(const Layout& l, const std::vector<Vec2>& p, float radius, const std::string& when,
                Clash& worst) {
    for (std::size_t i = 0; i < l.markers.size(); ++i) {
        const MarkerDef& mi = l.markers[i];
        for (std::size_t k = 0; k < l.markers.size(); ++k) {
            if (k == i || l.markers[k].color != mi.color) continue;
            // The dot's bounding box against the window rectangle.
            const float gx = std::abs(p[k].x - p[i].x) - (mi.window_w / 2.0F + radius);
            const float gy = std::abs(p[k].y - p[i].y) - (mi.window_h / 2.0F + radius);
            const float slack = std::max(gx, gy);
            if (slack < worst.slack) {
                worst.slack = slack;
                worst.what = when + ": " + l.markers[k].name + " in the window of " + mi.name;
            }
        }
    }
}

TEST(DefaultLayout, NoSameColourDotEntersAnotherMarkersWindow) {
    const Layout& l = shipped().layout;
    const SynthSession& s = session();
    const float radius = static_cast<float>(s.options().dot_radius_px);
    std::vector<float> w(l.blendshapes.size());
    std::vector<Vec2> p(l.markers.size());
    Clash worst;
    for (int f = 0; f < s.frameCount(); ++f) {
        s.truth(f, w, p);
        std::string when = "frame " + std::to_string(f);
        for (std::size_t g = 0; g < l.groups.size(); ++g) {
            const FrameRange r = s.schedule().groups[g];
            if (f >= r.first && f <= r.last) when += " (pose " + l.groups[g].name + ")";
        }
        checkFrame(l, p, radius, when, worst);
    }
    EXPECT_GT(worst.slack, 0.0F) << worst.what;
    std::printf("closest same-colour approach: %.1f px to spare (%s)\n", worst.slack, worst.what.c_str());
    RecordProperty("min_slack_px", std::to_string(worst.slack));
}

TEST(DefaultLayout, NoDotLeavesTheFrame) {
    const Layout& l = shipped().layout;
    const SynthSession& s = session();
    const float r = static_cast<float>(s.options().dot_radius_px);
    std::vector<float> w(l.blendshapes.size());
    std::vector<Vec2> p(l.markers.size());
    for (int f = 0; f < s.frameCount(); ++f) {
        s.truth(f, w, p);
        for (std::size_t m = 0; m < l.markers.size(); ++m) {
            ASSERT_TRUE(p[m].x - r >= 0.0F && p[m].x + r <= 1279.0F && p[m].y - r >= 0.0F &&
                        p[m].y + r <= 719.0F)
                << l.markers[m].name << " at (" << p[m].x << ", " << p[m].y << ") frame " << f;
        }
    }
}

// The thesis found nearly parallel blendshapes make weights jump between them: the default
// layout's shapes must stay tell-apart-able in the synthetic face (cosine below 0.95).
// Opposite ones (jawLeft, jawRight) are fine: the weights are non-negative.
TEST(DefaultLayout, BlendshapesOfARegionAreDistinguishable) {
    const Layout& l = shipped().layout;
    const synth::FaceModel model(l, 1280, 720, 1);
    for (std::size_t a = 0; a < l.blendshapes.size(); ++a) {
        for (std::size_t b = a + 1; b < l.blendshapes.size(); ++b) {
            if (l.groups[l.blendshapes[a].group].region != l.groups[l.blendshapes[b].group].region) continue;
            double ab = 0.0, aa = 0.0, bb = 0.0;
            for (std::size_t m = 0; m < l.markers.size(); ++m) {
                const Vec2 da = model.displacement(static_cast<int>(a))[m];
                const Vec2 db = model.displacement(static_cast<int>(b))[m];
                ab += da.x * db.x + da.y * db.y;
                aa += da.x * da.x + da.y * da.y;
                bb += db.x * db.x + db.y * db.y;
            }
            EXPECT_LT(ab / std::sqrt(aa * bb), 0.95)
                << l.blendshapes[a].name << " vs " << l.blendshapes[b].name;
        }
    }
}

TEST(DefaultLayout, BuiltInCopyIsTheShippedFile) {
    std::FILE* f = std::fopen(FACEBOX_SOURCE_DIR "/config/facebox.toml", "rb");
    ASSERT_NE(f, nullptr);
    std::string text;
    char buf[4096];
    for (std::size_t n; (n = std::fread(buf, 1, sizeof buf, f)) > 0;) text.append(buf, n);
    std::fclose(f);
    EXPECT_EQ(std::string(defaultConfigText()), text) << "re-run cmake to refresh the built-in copy";
    EXPECT_EQ(defaultConfig().layout.markers.size(), shipped().layout.markers.size());
}

TEST(DefaultLayout, SvgShowsEveryMarker) {
    const std::string svg = layoutSvg(shipped());
    EXPECT_EQ(svg.rfind("<?xml", 0), 0U);
    EXPECT_NE(svg.find("</svg>"), std::string::npos);
    for (const MarkerDef& m : shipped().layout.markers) {
        EXPECT_NE(svg.find(">" + m.name + "</text>"), std::string::npos) << m.name;
    }
    EXPECT_NE(svg.find(">eye left</text>"), std::string::npos);  // the [[eye]] windows
    EXPECT_NE(svg.find(">eye right</text>"), std::string::npos);
}

}  // namespace
}  // namespace facebox
