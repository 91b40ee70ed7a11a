// Tests of the rig synth (hal/synth/rig*.{hpp,cpp}, `facebox synth --rig`), on the Face Cap
// head (Face Cap by Bannaflak, https://www.bannaflak.com/face-cap): the rig loads and rejects a
// damaged copy; a dot lands where the camera model's formula puts it; the rendered dot's
// centroid sits on its truth; the written files agree with the timeline; a short clip goes
// through `facebox calibrate` and `facebox replay` and the figures the issue measures are
// printed. The rig folder is FACEBOX_RIG_DIR, else ../shared/data/facecap beside the source
// tree; tests skip when it is missing. FACEBOX_RIG_FULL=1 runs the clip at full length (the
// whole recorded performance: minutes, for the baseline in docs/SYNTH.md); FACEBOX_RIG_ARGS adds
// synth options, FACEBOX_RIG_TRACKING lines to the config's [tracking].
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "../support/rig_dir.hpp"
#include "firmware-app/cli/commands.hpp"
#include "firmware-app/config/config.hpp"
#include "firmware-app/config/default_config.hpp"
#include "firmware-app/cli/offline.hpp"
#include "firmware-app/storage/profile_io.hpp"
#include "hal/lens.hpp"
#include "hal/synth/rig.hpp"
#include "hal/synth/rig_render.hpp"
#include "hal/synth/rig_session.hpp"
#include "pipeline/error.hpp"
#include "pipeline/pipeline.hpp"
#include "pipeline/calibration.hpp"
#include "pipeline/profile.hpp"
#include "pipeline/slip.hpp"
#include "pipeline/solver.hpp"

#include "../support/numeric_csv.hpp"
#include "../support/sanitizers.hpp"

namespace facebox {
namespace {

namespace fs = std::filesystem;

using testing::rigDir;

std::string slurp(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    std::ostringstream s;
    s << in.rdbuf();
    return s.str();
}

int runCli(const std::vector<std::string>& args) {
    CLI::App app;
    int code = -1;
    addSynthCommand(app, code);
    addCalibrateCommand(app, code);
    addReplayCommand(app, code);
    std::vector<const char*> argv = {"facebox"};
    for (const std::string& a : args) argv.push_back(a.c_str());
    app.parse(static_cast<int>(argv.size()), argv.data());
    return code;
}

using testing::Csv;

Csv readCsv(const std::filesystem::path& path) { return testing::readCsv(path.string()); }

fs::path freshDir(const std::string& name) {
    const fs::path dir = fs::path(FACEBOX_BINARY_DIR) / name;
    fs::remove_all(dir);
    fs::create_directories(dir);
    return dir;
}

// A short session: quick calibration timing, `seconds` of performance.
RigSynthOptions shortOptions(double seconds) {
    RigSynthOptions o;
    o.rig_dir = rigDir();
    o.rest_frames = 8;
    o.ramp_frames = 6;
    o.hold_frames = 6;
    o.performance_seconds = seconds;
    return o;
}

TEST(Rig, LoadsTheFaceCapHead) {
    REQUIRE_RIG();
    const synth::Rig rig = synth::Rig::load(rigDir());
    EXPECT_EQ(rig.vertexCount(), 2694);
    EXPECT_EQ(rig.targetCount(), 52);
    EXPECT_EQ(rig.triangleCount(), 5032);
    EXPECT_EQ(rig.targetIndex("browDownLeft"), rig.targetIndex("browDown_L"));
    EXPECT_EQ(rig.targetNames()[static_cast<std::size_t>(rig.targetIndex("jawOpen"))], "jawOpen");
    EXPECT_EQ(rig.targetIndex("noSuchShape"), -1);
    EXPECT_EQ(synth::arkitName("mouthSmile_R"), "mouthSmileRight");
    // jawOpen moves the chin by the README's 46.5 mm at most.
    float largest = 0.0F;
    for (const Eigen::Vector3f& d : rig.delta(rig.targetIndex("jawOpen")))
        largest = std::max(largest, d.norm());
    EXPECT_NEAR(largest, 0.0465F, 0.001F);
    // Deforming is neutral + w * delta.
    std::vector<float> w(52, 0.0F);
    w[static_cast<std::size_t>(rig.targetIndex("jawOpen"))] = 0.5F;
    std::vector<Eigen::Vector3f> v(2694);
    rig.deform(w, v);
    const Eigen::Vector3f expect =
        rig.neutral()[954] + 0.5F * rig.delta(rig.targetIndex("jawOpen"))[954];
    EXPECT_LT((v[954] - expect).norm(), 1e-7F);
    // Every dot is on a vertex of the rig; names are unique.
    for (const synth::RigDot& d : synth::rigDots())
        EXPECT_LT(d.vertex, rig.vertexCount()) << d.marker;
}

TEST(Rig, DamagedFilesAreClearErrors) {
    REQUIRE_RIG();
    const fs::path dir = freshDir("test_rig_damaged");
    fs::copy_file(rigDir() + "/rig.json", dir / "rig.json");
    const std::string bin = slurp(rigDir() + "/rig.bin");
    std::ofstream(dir / "rig.bin", std::ios::binary) << bin.substr(0, bin.size() - 12);
    try {
        (void)synth::Rig::load(dir.string());
        ADD_FAILURE() << "a truncated rig.bin loaded";
    } catch (const Error& e) {
        EXPECT_NE(std::string(e.what()).find("1773756 bytes, but rig.json"), std::string::npos)
            << e.what();
    }
    EXPECT_THROW((void)synth::Rig::load((dir / "missing").string()), Error);
    std::ofstream(dir / "perf.csv") << "time_s,jawOpen,notATarget\n0,0,0\n";
    const synth::Rig rig = synth::Rig::load(rigDir());
    EXPECT_THROW((void)synth::RigPerformance::load((dir / "perf.csv").string(), rig), Error);
    fs::remove_all(dir);
}

TEST(Rig, PerformanceIsResampledLinearly) {
    REQUIRE_RIG();
    const synth::Rig rig = synth::Rig::load(rigDir());
    const auto perf = synth::RigPerformance::load(rigDir() + "/performance.csv", rig);
    EXPECT_EQ(perf.rows(), 335);
    EXPECT_NEAR(perf.duration(), 334.0 / 30.0, 0.05);
    std::vector<float> a(52), b(52), mid(52);
    perf.sample(1.0, a);
    perf.sample(1.0 + 1.0 / 30.0, b);
    perf.sample(1.0 + 0.5 / 30.0, mid);
    const auto jaw = static_cast<std::size_t>(rig.targetIndex("jawOpen"));
    EXPECT_NEAR(mid[jaw], 0.5F * (a[jaw] + b[jaw]), 2e-3F);
}

// The pinhole model written out independently: camera at target + d * (0, sin t, cos t),
// looking at the target, x = the rig's x; then OpenCV's distortion.
Vec2 expectedPixel(const Eigen::Vector3f& p, double fx, double k1, double p1) {
    const Eigen::Vector3d target(0.0, -0.005, 0.055);
    const Eigen::Vector3d cam = target + 0.27 * Eigen::Vector3d(0.0, 0.0, 1.0);
    const Eigen::Vector3d d = p.cast<double>() - cam;
    const double x = d.x() / -d.z();
    const double y = -d.y() / -d.z();
    const double r2 = x * x + y * y;
    const double xd = x * (1.0 + k1 * r2) + p1 * 2.0 * x * y;
    const double yd = y * (1.0 + k1 * r2) + p1 * (r2 + 2.0 * y * y);
    return {static_cast<float>(fx * xd + 639.5), static_cast<float>(fx * yd + 359.5)};
}

TEST(RigSession, MarkerLandsWhereTheGeometrySays) {
    REQUIRE_RIG();
    RigSynthOptions o = shortOptions(0.2);
    o.lens = {-0.12, 0.0, 0.002, 0.0, 0.0};
    const RigSession session(defaultConfig().layout, o);
    const synth::Rig rig = synth::Rig::load(rigDir());
    const double fx = 640.0 / std::tan(35.0 * 3.141592653589793 / 180.0);
    EXPECT_NEAR(session.intrinsics()[0], fx, 1e-6);
    std::vector<float> w(52, 0.0F);
    w[static_cast<std::size_t>(rig.targetIndex("jawOpen"))] = 0.6F;
    w[static_cast<std::size_t>(rig.targetIndex("mouthSmile_L"))] = 0.4F;
    std::vector<Vec2> got(session.layout().markers.size());
    session.project(w, got);
    const int lip = session.layout().markerIndex("lip_d_c");
    const int v = session.dotVertices()[static_cast<std::size_t>(lip)];
    Eigen::Vector3f p = rig.neutral()[static_cast<std::size_t>(v)];
    p += 0.6F * rig.delta(rig.targetIndex("jawOpen"))[static_cast<std::size_t>(v)];
    p += 0.4F * rig.delta(rig.targetIndex("mouthSmile_L"))[static_cast<std::size_t>(v)];
    const Vec2 e = expectedPixel(p, fx, -0.12, 0.002);
    synth::RigCamera camera;
    camera.lens = o.lens;
    const Vec2 vertex = camera.projectWorld(p);
    EXPECT_NEAR(vertex.x, e.x, 0.01F);
    EXPECT_NEAR(vertex.y, e.y, 0.01F);
    // The marker is the paint's centroid: on the faceted mesh, a fraction of a pixel away.
    EXPECT_NEAR(got[static_cast<std::size_t>(lip)].x, e.x, 1.0F);
    EXPECT_NEAR(got[static_cast<std::size_t>(lip)].y, e.y, 1.0F);
    // The actor's left is the picture's right; the jaw drop moves the lower lip down ~90 px.
    const int l = session.layout().markerIndex("mouth_corner_l");
    const int r = session.layout().markerIndex("mouth_corner_r");
    EXPECT_GT(session.layout().markers[static_cast<std::size_t>(l)].at.x,
              session.layout().markers[static_cast<std::size_t>(r)].at.x);
    EXPECT_GT(got[static_cast<std::size_t>(lip)].y -
                  session.layout().markers[static_cast<std::size_t>(lip)].at.y,
              60.0F);
}

// Centroid of a colour's chroma distance (2B - R - G or 2G - R - B from U, V) around c.
Vec2 chromaCentroid(const std::vector<std::uint8_t>& f, int width, Vec2 c, bool blue) {
    double sx = 0, sy = 0, sm = 0;
    for (int y = static_cast<int>(c.y) - 12; y <= static_cast<int>(c.y) + 12; ++y) {
        // Chroma is co-sited with the even pixel: one sample per pair, at the even pixel.
        for (int x = (static_cast<int>(c.x) - 12) & ~1; x <= static_cast<int>(c.x) + 12; x += 2) {
            const std::size_t pair = (static_cast<std::size_t>(y) * width + (x & ~1)) * 2;
            const double u = (f[pair + 1] - 128) / 224.0;
            const double v = (f[pair + 3] - 128) / 224.0;
            // BT.601: 2B - R - G = 3.544 U - 0.571 V ... up to scale; weigh by a threshold.
            const double d = blue ? 3.544 * u - 0.571 * v : -1.54 * u - 1.86 * v;
            const double m = std::clamp((d - 0.25) / 0.4, 0.0, 1.0);
            sx += m * x;
            sy += m * y;
            sm += m;
        }
    }
    return {static_cast<float>(sx / sm), static_cast<float>(sy / sm)};
}

// Largest per-frame motion of a marker over the performance segment, from the truth alone.
float fastestMotion(const RigSession& session, const char* marker) {
    const auto m = static_cast<std::size_t>(session.layout().markerIndex(marker));
    std::vector<float> w(session.layout().blendshapes.size());
    std::vector<Vec2> a(session.layout().markers.size());
    std::vector<Vec2> b(a.size());
    float fastest = 0.0F;
    session.truth(session.schedule().performance_start, w, a);
    for (int f = session.schedule().performance_start + 1; f < session.frameCount(); ++f) {
        session.truth(f, w, b);
        fastest = std::max(fastest, std::hypot(b[m].x - a[m].x, b[m].y - a[m].y));
        std::swap(a, b);
    }
    return fastest;
}

TEST(RigSession, PerformancesMoveTheLowerLipFast) {
    REQUIRE_RIG();
    RigSynthOptions o = shortOptions(0.0);
    o.performance = RigPerformanceKind::Fast;
    EXPECT_GT(fastestMotion(RigSession(defaultConfig().layout, o), "lip_d_c"), 30.0F);
    o.performance = RigPerformanceKind::Recorded;  // the recording's jaw drops: ~40 px a frame
    EXPECT_GT(fastestMotion(RigSession(defaultConfig().layout, o), "lip_d_c"), 30.0F);
    o.performance = RigPerformanceKind::Speech;
    const RigSession speech(defaultConfig().layout, o);
    EXPECT_GT(fastestMotion(speech, "lip_d_c"), 5.0F);
    EXPECT_EQ(speech.frameCount() - speech.schedule().performance_start, 601);  // 10 s at 60 fps
    o.speed = 2.0;
    const RigSession faster(defaultConfig().layout, o);
    EXPECT_EQ(faster.frameCount() - faster.schedule().performance_start, 301);
}

TEST(RigSession, BlurDriftAndSlipDoWhatTheySay) {
    REQUIRE_RIG();
    RigSynthOptions o = shortOptions(0.5);
    RigSession plain(defaultConfig().layout, o);
    o.exposure = 0.8;
    o.drift = 0.2;
    o.slip_px = 8.0;
    o.slip_deg = 2.0;
    RigSession effects(defaultConfig().layout, o);
    const std::size_t bytes = 1280U * 720U * 2U;
    std::vector<std::uint8_t> a(bytes), b(bytes);
    // Slip: a similarity of the whole picture, within its amplitude.
    const int f = effects.frameCount() - 1;
    std::vector<float> w(plain.layout().blendshapes.size());
    std::vector<Vec2> pa(plain.layout().markers.size()), pb(pa.size());
    plain.truth(f, w, pa);
    effects.truth(f, w, pb);
    float moved = 0.0F;
    for (std::size_t i = 0; i < pa.size(); ++i) {
        const float d = std::hypot(pb[i].x - pa[i].x, pb[i].y - pa[i].y);
        EXPECT_LT(d, 8.0F * 1.415F + 0.035F * 700.0F);  // +-8 px each way, +-2 degrees
        moved = std::max(moved, d);
    }
    EXPECT_GT(moved, 0.5F);
    // Blur: averaging renders of a still pose changes nothing; a moving one is smeared.
    auto differing = [&](int frame) {
        plain.render(frame, a);
        RigSynthOptions ob = shortOptions(0.5);
        ob.exposure = 0.8;
        RigSession blurred(defaultConfig().layout, ob);
        blurred.render(frame, b);
        std::size_t n = 0;
        for (std::size_t i = 0; i < bytes; ++i) n += a[i] != b[i] ? 1 : 0;
        return n;
    };
    EXPECT_LT(differing(3), bytes / 1000);  // rest
    const int ramp = plain.schedule()
                         .groups[static_cast<std::size_t>(plain.layout().groupIndex("jaw_open"))]
                         .first -
                     3;
    EXPECT_GT(differing(ramp), bytes / 1000);
    // Drift: the same frame, brighter or darker by up to 20 %.
    RigSynthOptions od = shortOptions(0.5);
    od.drift = 0.2;
    RigSession drifting(defaultConfig().layout, od);
    double ratio_lo = 10.0, ratio_hi = 0.0;
    for (const int frame : {0, 120, 240}) {
        plain.render(frame, a);
        drifting.render(frame, b);
        double ya = 0, yb = 0;
        for (std::size_t i = 0; i < bytes; i += 2) {
            ya += a[i] - 16.0;
            yb += b[i] - 16.0;
        }
        ratio_lo = std::min(ratio_lo, yb / ya);
        ratio_hi = std::max(ratio_hi, yb / ya);
    }
    EXPECT_GT(ratio_lo, 0.78);
    EXPECT_LT(ratio_hi, 1.22);
    EXPECT_GT(ratio_hi - ratio_lo, 0.02);
}

TEST(RigSession, RenderedDotsSitOnTheirTruth) {
    REQUIRE_RIG();
    RigSynthOptions o = shortOptions(0.2);
    o.noise_sigma = 0.0;
    RigSession session(defaultConfig().layout, o);
    std::vector<std::uint8_t> frame(1280U * 720U * 2U);
    std::vector<std::uint8_t> visible(session.layout().markers.size());
    const int f = session.schedule()
                      .groups[static_cast<std::size_t>(session.layout().groupIndex("smile"))]
                      .first;
    session.render(f, frame, visible);
    std::vector<float> w(session.layout().blendshapes.size());
    std::vector<Vec2> truth(session.layout().markers.size());
    session.truth(f, w, truth);
    EXPECT_EQ(w[static_cast<std::size_t>(session.layout().blendshapeIndex("mouthSmileLeft"))],
              1.0F);
    for (const char* name : {"nose_bridge", "cheek_l_3", "lip_u_l", "chin_c", "brow_r_2"}) {
        const auto m = static_cast<std::size_t>(session.layout().markerIndex(name));
        EXPECT_EQ(visible[m], 1) << name;
        const Vec2 c = chromaCentroid(frame, 1280, truth[m],
                                      session.layout().markers[m].color == MarkerColor::Blue);
        // Within a third of a pixel (this centroid is a crude key: thresholded, 4:2:2 chroma).
        EXPECT_NEAR(c.x, truth[m].x, 0.35F) << name;
        EXPECT_NEAR(c.y, truth[m].y, 0.35F) << name;
    }
}

TEST(RigSynthCommand, WritesTheSameFilesAsTheBuiltInSynth) {
    REQUIRE_RIG();
    const fs::path dir = freshDir("test_rig_synth_cmd");
    const std::string out = (dir / "s").string();
    ASSERT_EQ(
        runCli({"synth", "--rig", rigDir(), "--out", out, "--rest-frames", "6", "--ramp-frames",
                "2", "--hold-frames", "5", "--seconds", "0.05", "--performance", "fast", "-q"}),
        0);
    // 6 rest + (14 groups + 7 eye steps) x 9 = 195 calibration frames, then 0.05 s at 60 fps
    // (4 frames).
    const auto session = nlohmann::json::parse(slurp(dir / "s" / "session.json"));
    EXPECT_EQ(session.at("schedule").at("performance_start"), 195);
    EXPECT_EQ(session.at("schedule").at("eye_steps").at("eyes_squint"),
              nlohmann::json::array({190, 191}));
    const int frames = session.at("schedule").at("total_frames").get<int>();
    EXPECT_EQ(frames, 199);
    EXPECT_EQ(fs::file_size(dir / "s" / "frames.yuyv"),
              static_cast<std::uintmax_t>(frames) * 1280 * 720 * 2);
    EXPECT_NE(slurp(dir / "s" / "README.md")
                  .find("Face Cap by Bannaflak (https://www.bannaflak.com/face-cap)"),
              std::string::npos);
    const Config config = loadConfig((dir / "s" / "facebox.toml").string());
    EXPECT_EQ(config.camera.fps, 60);
    EXPECT_EQ(config.camera.source, "yuyv:frames.yuyv@1280x720");
    ASSERT_EQ(config.layout.markers.size(), defaultConfig().layout.markers.size());
    const std::string cal = slurp(dir / "s" / "calibration.txt");
    EXPECT_EQ(cal.rfind("--rest 2-4\n--pose brows_up=10-11\n", 0), 0U) << cal;
    EXPECT_NE(cal.find("--pose eyes_look_left=136-137\n"), std::string::npos) << cal;
    // The eyes: [[eye]] windows on the rig's openings; truth_eyes.csv with the built-in
    // synth's columns.
    ASSERT_EQ(config.layout.eyes.size(), 2U);
    EXPECT_GE(config.layout.eyes[0].window_w, 112);
    const Csv eyes = readCsv(dir / "s" / "truth_eyes.csv");
    ASSERT_EQ(eyes.rows.size(), static_cast<std::size_t>(frames));
    ASSERT_EQ(eyes.header.size(), 2U + 14U + 4U + 8U);
    EXPECT_EQ(eyes.header[2], "eyeBlinkLeft");
    EXPECT_EQ(eyes.header[20], "left_pupil_x");
    EXPECT_EQ(eyes.rows[173][2], 1.0) << "eyes_closed's hold: eyeBlinkLeft 1";
    EXPECT_GT(eyes.rows[137][20], eyes.rows[3][20] + 3.0) << "looking left: the pupil toward +x";
    // The lids as rendered: open at rest around the pupil, NaN when closed.
    EXPECT_LT(eyes.rows[3][22], eyes.rows[3][21]) << "upper lid above the pupil";
    EXPECT_GT(eyes.rows[3][23], eyes.rows[3][21]) << "lower lid below it";
    EXPECT_GT(eyes.rows[3][23] - eyes.rows[3][22], 15.0);
    EXPECT_TRUE(std::isnan(eyes.rows[173][22])) << "closed";
    const Csv w = readCsv(dir / "s" / "truth_weights.csv");
    const Csv m = readCsv(dir / "s" / "truth_markers.csv");
    const Csv v = readCsv(dir / "s" / "truth_visible.csv");
    ASSERT_EQ(w.rows.size(), static_cast<std::size_t>(frames));
    ASSERT_EQ(m.rows.size(), static_cast<std::size_t>(frames));
    ASSERT_EQ(v.rows.size(), static_cast<std::size_t>(frames));
    EXPECT_EQ(w.header.size(), 2 + config.layout.blendshapes.size());
    EXPECT_EQ(m.header[2], config.layout.markers[0].name + "_x");
    // Rest frames: zero weights, every marker at the config's `at` (rounded to 0.1 px), seen.
    for (std::size_t c = 2; c < w.header.size(); ++c) EXPECT_EQ(w.rows[3][c], 0.0);
    for (std::size_t i = 0; i < config.layout.markers.size(); ++i) {
        EXPECT_NEAR(m.rows[3][2 + 2 * i], config.layout.markers[i].at.x, 0.051)
            << config.layout.markers[i].name;
        EXPECT_NEAR(m.rows[3][3 + 2 * i], config.layout.markers[i].at.y, 0.051)
            << config.layout.markers[i].name;
        EXPECT_EQ(v.rows[3][2 + i], 1.0) << config.layout.markers[i].name;
    }
    // jaw_open's hold: jawOpen at 1, the other blendshapes 0, the lower lip ~140 px down.
    const int g = config.layout.groupIndex("jaw_open");
    const int hold = 6 + g * 9 + 2 + 2;
    const int jaw = config.layout.blendshapeIndex("jawOpen");
    for (std::size_t c = 2; c < w.header.size(); ++c) {
        EXPECT_EQ(w.rows[static_cast<std::size_t>(hold)][c],
                  static_cast<int>(c) - 2 == jaw ? 1.0 : 0.0)
            << w.header[c];
    }
    const auto lip = static_cast<std::size_t>(config.layout.markerIndex("lip_d_c"));
    EXPECT_GT(m.rows[static_cast<std::size_t>(hold)][3 + 2 * lip] - m.rows[3][3 + 2 * lip], 100.0);
    // Smile is shared between mouthSmileLeft and mouthSmileRight by the rig's own motion:
    // the picture's right (actor's left) mouth corner goes mostly to mouthSmileLeft.
    const BlendshapeDef& left =
        config.layout
            .blendshapes[static_cast<std::size_t>(config.layout.blendshapeIndex("mouthSmileLeft"))];
    EXPECT_GT(left.influence[static_cast<std::size_t>(config.layout.markerIndex("mouth_corner_l"))],
              0.8F);
    EXPECT_LT(left.influence[static_cast<std::size_t>(config.layout.markerIndex("mouth_corner_r"))],
              0.2F);
    EXPECT_THROW(runCli({"synth", "--rig", rigDir(), "--out", out, "--performance", "slow"}),
                 Error);
    EXPECT_THROW(runCli({"synth", "--rig", rigDir(), "--out", out, "--lens", "0.1,0.2"}), Error);
    EXPECT_THROW(runCli({"synth", "--rig", (dir / "nothing").string(), "--out", out}), Error);
    EXPECT_THROW(runCli({"synth", "--out", out, "--performance", "fast"}), Error);  // needs --rig
    fs::remove_all(dir);
}

struct Figures {
    int frames = 0;
    int lost_frames = 0;       // performance frames with any marker lost
    int lost_visible = 0;      // ... with a marker lost while its dot is visible
    double marker_rmse = 0.0;  // tracked markers (not lost), px
    double weight_rmse = 0.0;
    double weight_rmse_lost = 0.0;   // on frames with a lost marker
    double weight_rmse_other = 0.0;  // on the others
    double worst = 0.0;
    double weight_rmse_perfect = 0.0;  // the same profile solved from the true marker centres
    double worst_perfect = 0.0;        // ... and its worst single error
    int captured_frames = 0;           // ... with a marker flagged tracked but > 5 px from its dot
    std::vector<int> captured_per_marker;
    std::vector<int> lost_per_marker;
    std::vector<int> longest_run;
    int longest_visible_run = 0;  // the longest a marker stayed lost with its dot in view
};

// Calibrates with the real command and replays with the daemon's pipeline (the same code as
// `facebox replay`, here in-process to see each marker's lost flag).
Figures calibrateAndReplay(const fs::path& dir) {
    const fs::path s = dir / "s";
    const std::string input = "yuyv:" + (s / "frames.yuyv").string() + "@1280x720";
    std::vector<std::string> args = {"calibrate", "-q",  "--config", (s / "facebox.toml").string(),
                                     "--input",   input, "--out",    (s / "profile.json").string()};
    std::istringstream cal(slurp(s / "calibration.txt"));
    std::string word;
    while (cal >> word) args.push_back(word);
    EXPECT_EQ(runCli(args), 0);
    EXPECT_EQ(
        runCli({"replay", "-q", "--config", (s / "facebox.toml").string(), "--profile",
                (s / "profile.json").string(), "--input", input, "--out", (s / "w.csv").string()}),
        0);
    const Config config = loadConfig((s / "facebox.toml").string());
    const Csv replayed = readCsv(s / "w.csv");
    const Csv truth_w = readCsv(s / "truth_weights.csv");
    const Csv truth_m = readCsv(s / "truth_markers.csv");
    const Csv visible = readCsv(s / "truth_visible.csv");
    const auto session = nlohmann::json::parse(slurp(s / "session.json"));
    const int start = session.at("schedule").at("performance_start").get<int>();

    Figures fig;
    const std::size_t nm = config.layout.markers.size();
    fig.lost_per_marker.assign(nm, 0);
    fig.captured_per_marker.assign(nm, 0);
    fig.longest_run.assign(nm, 0);
    std::vector<int> run(nm, 0);
    std::vector<int> visible_run(nm, 0);
    // FACEBOX_RIG_DUMP=FILE: per performance frame and marker, where the tracker put it
    // (columns <marker>_state: 0 tracked on its dot, 1 tracked > 5 px off, 2 lost with the dot
    // in view, 3 lost and hidden; <marker>_err: px from the truth, tracked only).
    std::ofstream dump;
    if (const char* d = std::getenv("FACEBOX_RIG_DUMP")) {
        dump.open(d);
        dump << "frame";
        for (const auto& m : config.layout.markers) dump << ',' << m.name << "_state," << m.name << "_err";
        dump << '\n';
    }
    const auto profile =
        std::make_shared<const Profile>(loadProfile((s / "profile.json").string()));
    // With [camera.lens] (synth --lens writes it), as replay: the profile is undistorted, so
    // the perfect tracker's true centres are undistorted too.
    const auto lens = makeLens(config.camera);
    Pipeline pipeline(config.layout, config.pipeline, lens.get());
    pipeline.setProfile(profile, true);
    BlendshapeSolver perfect(config.layout, config.pipeline.solver, *profile);
    const std::vector<char> rigid = rigidMarkers(config.layout);
    std::vector<MarkerObservation> all_tracked(nm);
    for (MarkerObservation& o : all_tracked) o.lost = false;
    std::vector<Vec2> true_pos(nm);
    std::vector<float> perfect_w(config.layout.blendshapes.size());
    std::vector<float> residuals(perfect.regionCount());
    double se_p = 0;
    FrameResult result = pipeline.makeResult();
    auto source = openOfflineInput(config, input);
    FrameView frame;
    double se_m = 0, se_l = 0, se_o = 0;
    std::size_t n_m = 0, n_l = 0, n_o = 0;
    for (int f = 0; source->read(frame) == ReadStatus::Ok; ++f) {
        pipeline.process(frame, result);
        const auto row = static_cast<std::size_t>(f);
        // The columns: the blendshapes, then (the rig's layout has [[eye]]s) the eye channels
        // and the eye angles.
        const std::size_t nb = result.weights.size();
        const std::size_t ne = result.eye_weights.size();
        EXPECT_EQ(replayed.header.size(), 2 + nb + ne + result.eye_angles.size());
        for (std::size_t c = 2; c < replayed.header.size(); ++c) {
            const std::size_t k = c - 2;
            const float v = k < nb        ? result.weights[k]
                            : k < nb + ne ? result.eye_weights[k - nb]
                                          : result.eye_angles[k - nb - ne];
            EXPECT_TRUE(std::isfinite(replayed.rows[row][c]));
            EXPECT_NEAR(replayed.rows[row][c], v, 1e-4) << "replay = the pipeline, " << replayed.header[c];
        }
        if (f < start) continue;
        ++fig.frames;
        bool any = false;
        bool any_visible = false;
        bool any_captured = false;
        if (dump.is_open()) dump << f;
        for (std::size_t i = 0; i < nm; ++i) {
            if (result.markers[i].lost) {
                any = true;
                const bool in_view = visible.rows[row][2 + i] == 1.0;
                any_visible = any_visible || in_view;
                ++fig.lost_per_marker[i];
                fig.longest_run[i] = std::max(fig.longest_run[i], ++run[i]);
                visible_run[i] = in_view ? visible_run[i] + 1 : 0;
                fig.longest_visible_run = std::max(fig.longest_visible_run, visible_run[i]);
                if (dump.is_open()) dump << ',' << (in_view ? 2 : 3) << ",0";
                continue;
            }
            run[i] = 0;
            visible_run[i] = 0;
            const double dx = result.markers[i].pos.x - truth_m.rows[row][2 + 2 * i];
            const double dy = result.markers[i].pos.y - truth_m.rows[row][3 + 2 * i];
            se_m += dx * dx + dy * dy;
            ++n_m;
            if (dx * dx + dy * dy > 25.0) {
                any_captured = true;
                ++fig.captured_per_marker[i];
            }
            if (dump.is_open()) {
                dump << ',' << (dx * dx + dy * dy > 25.0 ? 1 : 0) << ',' << std::sqrt(dx * dx + dy * dy)
                     << ';' << result.markers[i].pos.x << ';' << result.markers[i].pos.y;
            }
        }
        if (dump.is_open()) dump << '\n';
        fig.captured_frames += any_captured ? 1 : 0;
        for (std::size_t i = 0; i < nm; ++i) {
            true_pos[i] = {static_cast<float>(truth_m.rows[row][2 + 2 * i]),
                           static_cast<float>(truth_m.rows[row][3 + 2 * i])};
        }
        if (lens) lens->undistort(true_pos, true_pos);  // in place: it copies in first
        if (std::find(rigid.begin(), rigid.end(), 1) != rigid.end()) {
            // As the pipeline: the slip the rigid markers show, removed before the solve.
            const Similarity slip = estimateSimilarity(profile->rest, true_pos, rigid);
            for (Vec2& p : true_pos) p = slip.undo(p);
        }
        perfect.solve(true_pos, all_tracked, perfect_w, residuals);
        for (std::size_t j = 0; j < perfect_w.size(); ++j) {
            const double e = perfect_w[j] - truth_w.rows[row][2 + j];
            se_p += e * e;
            fig.worst_perfect = std::max(fig.worst_perfect, std::abs(e));
        }
        fig.lost_frames += any ? 1 : 0;
        fig.lost_visible += any_visible ? 1 : 0;
        for (std::size_t j = 0; j < result.weights.size(); ++j) {
            const double e = result.weights[j] - truth_w.rows[row][2 + j];
            fig.worst = std::max(fig.worst, std::abs(e));
            (any ? se_l : se_o) += e * e;
            (any ? n_l : n_o) += 1;
        }
    }
    auto rms = [](double se, std::size_t n) {
        return n == 0 ? 0.0 : std::sqrt(se / static_cast<double>(n));
    };
    fig.marker_rmse = rms(se_m, n_m);
    fig.weight_rmse = rms(se_l + se_o, n_l + n_o);
    fig.weight_rmse_lost = rms(se_l, n_l);
    fig.weight_rmse_other = rms(se_o, n_o);
    fig.weight_rmse_perfect = rms(se_p, n_l + n_o);
    std::cout << "rig clip: " << fig.frames << " performance frames, " << fig.lost_frames
              << " with a lost marker (" << fig.lost_visible << " with a visible dot lost), "
              << fig.captured_frames << " with a marker tracked > 5 px off its dot; longest "
              << "loss of a visible dot " << fig.longest_visible_run << " frames; marker RMSE "
              << fig.marker_rmse << " px; weight RMSE " << fig.weight_rmse
              << " (frames with a lost marker " << fig.weight_rmse_lost << ", others "
              << fig.weight_rmse_other << "); worst error " << fig.worst
              << "; with perfect tracking (true centres, same profile) weight RMSE "
              << fig.weight_rmse_perfect << ", worst " << fig.worst_perfect << "\n";
    for (std::size_t i = 0; i < nm; ++i) {
        if (fig.lost_per_marker[i] > 0 || fig.captured_per_marker[i] > 0) {
            std::cout << "  " << config.layout.markers[i].name << ": lost "
                      << fig.lost_per_marker[i] << " frames, longest run " << fig.longest_run[i]
                      << "; tracked > 5 px off " << fig.captured_per_marker[i] << " frames\n";
        }
    }
    return fig;
}

TEST(RigSynthCommand, ShortClipCalibratesAndReplays) {
    REQUIRE_RIG();
    const bool full = std::getenv("FACEBOX_RIG_FULL") != nullptr;
    // FACEBOX_RIG_SESSION=DIR: render into DIR once and keep it; later runs with the same DIR
    // replay the kept footage (iterating on the tracker without re-rendering).
    const char* keep = std::getenv("FACEBOX_RIG_SESSION");
    const fs::path dir = keep != nullptr ? fs::path(keep) : freshDir("test_rig_clip");
    std::vector<std::string> args = {"synth", "--rig", rigDir(), "--out", (dir / "s").string(),
                                     "-q"};
    if (!full) {
        // Short: quick calibration, the first 1.2 s of the recorded performance.
        for (const char* a : {"--rest-frames", "8", "--ramp-frames", "5", "--hold-frames", "5",
                              "--seconds", "1.2"}) {
            args.emplace_back(a);
        }
    }
    if (const char* extra = std::getenv("FACEBOX_RIG_ARGS")) {  // e.g. "--performance fast"
        std::istringstream in(extra);
        std::string a;
        while (in >> a) args.push_back(a);
    }
    if (keep == nullptr || !fs::exists(dir / "s" / "frames.yuyv")) {
        ASSERT_EQ(runCli(args), 0);
        // e.g. FACEBOX_RIG_TRACKING='key = "window-luma"': lines added to the config's
        // [tracking] (once, when the session is rendered).
        if (const char* tracking = std::getenv("FACEBOX_RIG_TRACKING")) {
            const fs::path toml = dir / "s" / "facebox.toml";
            std::string text = slurp(toml);
            const auto at = text.find("[tracking]\n");
            ASSERT_NE(at, std::string::npos);
            text.insert(at + 11, std::string(tracking) + "\n");
            std::ofstream(toml) << text;
        }
    }
    const Figures fig = calibrateAndReplay(dir);
    EXPECT_GT(fig.frames, 0);
    EXPECT_TRUE(std::isfinite(fig.weight_rmse));
    EXPECT_LT(fig.weight_rmse, 0.5);  // a working calibration, not a target: see docs/SYNTH.md
    if (keep == nullptr) fs::remove_all(dir);
}

// Issue 12's targets on the recorded performance, through both of its lip curls (the first
// 6.5 s; quick calibration): marker RMSE <= 0.5 px, weight RMSE <= 0.04, worst error <= 0.35,
// every loss of a visible dot re-acquired within 3 frames (today 0.34 px, 0.021, 0.13, 2).
// Frames with a visible dot lost: 4 of 391 here (1.02 %; the whole performance 5 of 671,
// 0.75 %, docs/SYNTH.md), held at that.
TEST(RigSynthCommand, RecordedPerformanceThroughTheLipCurls) {
    REQUIRE_RIG();
    FACEBOX_SKIP_UNDER_SANITIZER();
    const fs::path dir = freshDir("test_rig_targets");
    ASSERT_EQ(runCli({"synth", "--rig", rigDir(), "--out", (dir / "s").string(), "-q",
                      "--rest-frames", "8", "--ramp-frames", "5", "--hold-frames", "5",
                      "--seconds", "6.5"}),
              0);
    const Figures fig = calibrateAndReplay(dir);
    ASSERT_EQ(fig.frames, 391);
    EXPECT_LE(fig.weight_rmse, 0.04);                // the targets
    EXPECT_LE(fig.marker_rmse, 0.5);
    EXPECT_LE(fig.worst, 0.35);
    EXPECT_LE(fig.longest_visible_run, 3);
    EXPECT_LE(fig.lost_visible, 4);                  // regression bounds
    EXPECT_LE(fig.captured_frames, 1);               // (0 today)
    EXPECT_LE(fig.weight_rmse_other, 0.03);          // frames with every marker held
    fs::remove_all(dir);
}

// Helmet slip (issue 12 item 4): the same short clip with the helmet sliding +-8 px and
// rotating +-2 degrees, the rig's two rigid dots marked: calibrated and solved without the
// slip, the weights are as good as without it (within 10 %; the full recorded performance's
// figures are in docs/SYNTH.md). Without the removal the slip costs several times that.
TEST(RigSynthCommand, SlipIsRemovedWithRigidMarkers) {
    FACEBOX_SKIP_UNDER_SANITIZER();
    REQUIRE_RIG();
    auto render = [&](const std::string& name, std::vector<std::string> extra) {
        const fs::path dir = freshDir(name);
        std::vector<std::string> args = {"synth",   "--rig", rigDir(), "--out", (dir / "s").string(),
                                         "-q",      "--rest-frames", "8", "--ramp-frames", "5",
                                         "--hold-frames", "5", "--seconds", "1.2", "--rigid"};
        args.insert(args.end(), extra.begin(), extra.end());
        EXPECT_EQ(runCli(args), 0);
        return dir;
    };
    const fs::path still_dir = render("test_rig_still", {});
    const Figures still = calibrateAndReplay(still_dir);
    const fs::path slip_dir = render("test_rig_slip", {"--slip-px", "8", "--slip-deg", "2"});
    const Figures slipping = calibrateAndReplay(slip_dir);
    ASSERT_GT(slipping.frames, 0);
    EXPECT_LT(slipping.weight_rmse, 1.1 * still.weight_rmse + 0.002)
        << "still " << still.weight_rmse << ", slipping " << slipping.weight_rmse;
    // The same slipping clip with no marker rigid (--rigid wrote the two into its config):
    // nothing is removed, and the slip reads as expression.
    const fs::path toml = slip_dir / "s" / "facebox.toml";
    std::string text = slurp(toml);
    ASSERT_NE(text.find("rigid = true\n"), std::string::npos);
    for (std::size_t at; (at = text.find("rigid = true\n")) != std::string::npos;) {
        text.erase(at, 13);
    }
    std::ofstream(toml) << text;
    const Figures kept = calibrateAndReplay(slip_dir);
    EXPECT_GT(kept.weight_rmse, 2.0 * slipping.weight_rmse)
        << "slip not removed " << kept.weight_rmse << ", removed " << slipping.weight_rmse;
    fs::remove_all(still_dir);
    fs::remove_all(slip_dir);
}

TEST(RigSynthCommand, CheckerboardCornersAreWhereTheTruthSays) {
    const fs::path dir = freshDir("test_rig_checkerboard");
    ASSERT_EQ(runCli({"synth", "--checkerboard", "9x6", "--out", (dir / "b").string(), "--frames",
                      "2", "--noise", "0", "--lens", "-0.2,0.05,0.001,0,0", "-q"}),
              0);
    const std::string frames = slurp(dir / "b" / "frames.yuyv");
    ASSERT_EQ(frames.size(), 2U * 1280 * 720 * 2);
    const Csv corners = readCsv(dir / "b" / "truth_corners.csv");
    ASSERT_EQ(corners.rows.size(), 2U);
    ASSERT_EQ(corners.header.size(), 2U + 2 * 54);
    const auto session = nlohmann::json::parse(slurp(dir / "b" / "session.json"));
    EXPECT_EQ(session.at("camera").at("k1").get<double>(), -0.2);
    auto luma = [&](int f, double x, double y) {
        const auto xi = static_cast<std::size_t>(std::lround(x));
        const auto yi = static_cast<std::size_t>(std::lround(y));
        return static_cast<unsigned char>(
            frames[static_cast<std::size_t>(f) * 1280 * 720 * 2 + (yi * 1280 + xi) * 2]);
    };
    // Around every true corner, the four quadrants alternate: diagonals alike, neighbours not.
    for (int f = 0; f < 2; ++f) {
        for (std::size_t k = 0; k < 54; ++k) {
            const double x = corners.rows[static_cast<std::size_t>(f)][2 + 2 * k];
            const double y = corners.rows[static_cast<std::size_t>(f)][3 + 2 * k];
            ASSERT_TRUE(x > 4 && y > 4 && x < 1275 && y < 715)
                << "corner " << k << " off the frame";
            const int a = luma(f, x - 3, y - 3);
            const int b = luma(f, x + 3, y - 3);
            const int c = luma(f, x - 3, y + 3);
            const int d = luma(f, x + 3, y + 3);
            EXPECT_LT(std::abs(a - d), 20) << "frame " << f << " corner " << k;
            EXPECT_LT(std::abs(b - c), 20) << "frame " << f << " corner " << k;
            EXPECT_GT(std::abs(a - b), 120) << "frame " << f << " corner " << k;
        }
    }
    fs::remove_all(dir);
}

}  // namespace
}  // namespace facebox
