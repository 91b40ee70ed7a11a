// Lens distortion (issue 12 item 3): hal/lens.hpp against the rig synth's own camera model and
// at the frame's corners; the pipeline's undistorted markers against the undistorted truth of
// a rig clip rendered through a known lens; a config without a lens unchanged; `facebox lens`
// on a rendered checkerboard and its errors. The rig clip needs the Face Cap rig (Face Cap by
// Bannaflak, https://www.bannaflak.com/face-cap; FACEBOX_RIG_DIR or ../shared/data/facecap)
// and skips without it; the rest needs nothing.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "../support/rig_dir.hpp"
#include "firmware-app/cli/commands.hpp"
#include "firmware-app/config/config.hpp"
#include "firmware-app/config/default_config.hpp"
#include "hal/frame_source.hpp"
#include "hal/lens.hpp"
#include "hal/synth/rig_render.hpp"
#include "hal/synth/rig_session.hpp"
#include "pipeline/error.hpp"
#include "pipeline/pipeline.hpp"

namespace facebox {
namespace {

namespace fs = std::filesystem;

// The lens the issue measures the rig with, on the rig synth's camera (70 degrees; 1280x720
// unless said).
constexpr double kK1 = -0.25, kK2 = 0.08, kP1 = 0.001, kP2 = -0.001;

LensConfig rigLens(int width = 1280, int height = 720) {
    synth::RigCamera camera;
    camera.width = width;
    camera.height = height;
    LensConfig l;
    l.fx = l.fy = camera.fx();
    l.cx = camera.cx();
    l.cy = camera.cy();
    l.k1 = kK1;
    l.k2 = kK2;
    l.p1 = kP1;
    l.p2 = kP2;
    return l;
}

// A 640x360 camera (a quarter of the pixels to render: the checkerboard tests stay quick).
constexpr const char* kSmallCameraConfig = R"([camera]
width = 640
height = 360

[[marker]]
name = "m1"
color = "blue"
at = [100.0, 100.0]
region = "upper"

[[group]]
name = "g1"
region = "upper"

[[blendshape]]
name = "browInnerUp"
group = "g1"
)";

using testing::rigDir;

fs::path freshDir(const std::string& name) {
    const fs::path dir = fs::path(FACEBOX_BINARY_DIR) / name;
    fs::remove_all(dir);
    fs::create_directories(dir);
    return dir;
}

int runCli(const std::vector<std::string>& args) {
    CLI::App app;
    int code = -1;
    addSynthCommand(app, code);
    addLensCommand(app, code);
    std::vector<const char*> argv = {"facebox"};
    for (const std::string& a : args) argv.push_back(a.c_str());
    app.parse(static_cast<int>(argv.size()), argv.data());
    return code;
}

// The frame's corners and edges, where the distortion is largest, and the centre.
std::vector<Vec2> awkwardPoints(float width = 1280.0F, float height = 720.0F) {
    std::vector<Vec2> p;
    for (const float x : {0.0F, 0.5F, 0.25F * width, 0.5F * (width - 1.0F), 0.8F * width,
                          width - 1.5F, width - 1.0F}) {
        for (const float y : {0.0F, 0.5F, 0.25F * height, 0.5F * (height - 1.0F), 0.8F * height,
                              height - 1.5F, height - 1.0F}) {
            p.push_back({x, y});
        }
    }
    return p;
}

TEST(Lens, RoundTripAtTheFrameCorners) {
    LensConfig fisheye = rigLens();
    fisheye.model = LensConfig::Model::Fisheye;
    fisheye.k1 = 0.05;
    fisheye.k2 = -0.02;
    fisheye.p1 = fisheye.p2 = 0.0;
    fisheye.k3 = 0.004;
    fisheye.k4 = -0.001;
    for (const LensConfig& config : {rigLens(), fisheye}) {
        SCOPED_TRACE(lensModelName(config.model));
        OpenCvLens lens(config);
        const std::vector<Vec2> in = awkwardPoints();
        lens.reserve(in.size());
        std::vector<Vec2> u(in.size()), back(in.size());
        lens.undistort(in, u);
        lens.distort(u, back);
        double moved = 0.0;
        for (std::size_t i = 0; i < in.size(); ++i) {
            EXPECT_NEAR(back[i].x, in[i].x, 2e-3) << "point " << in[i].x << ", " << in[i].y;
            EXPECT_NEAR(back[i].y, in[i].y, 2e-3) << "point " << in[i].x << ", " << in[i].y;
            moved = std::max(moved,
                             static_cast<double>(std::hypot(u[i].x - in[i].x, u[i].y - in[i].y)));
        }
        EXPECT_GT(moved, 20.0) << "the corners must move: the test would prove nothing";
        // And the other way round: undistort(distort(p)).
        lens.distort(in, u);
        lens.undistort(u, back);
        for (std::size_t i = 0; i < in.size(); ++i) {
            EXPECT_NEAR(back[i].x, in[i].x, 2e-3);
            EXPECT_NEAR(back[i].y, in[i].y, 2e-3);
        }
    }
    // No prediction stays no prediction.
    const OpenCvLens lens(rigLens());
    const float nan = std::numeric_limits<float>::quiet_NaN();
    const Vec2 none = lens.distortPoint({nan, nan});
    EXPECT_TRUE(std::isnan(none.x) && std::isnan(none.y));
}

// hal's lens undoes exactly the distortion the rig synth renders with (an independent copy of
// OpenCV's formula, hal/synth/rig_render.cpp): points over the whole frame.
TEST(Lens, UndoesTheRigSynthsDistortion) {
    synth::RigCamera distorted;
    distorted.lens = {kK1, kK2, kP1, kP2, 0.0};
    const synth::RigCamera ideal;
    std::vector<Vec2> image, truth;
    for (float x = -0.68F; x <= 0.68F; x += 0.085F) {
        for (float y = -0.38F; y <= 0.38F; y += 0.076F) {
            const Eigen::Vector3f cam(x, y, 1.0F);
            image.push_back(distorted.project(cam));
            truth.push_back(ideal.project(cam));
        }
    }
    OpenCvLens lens(rigLens());
    lens.reserve(image.size());
    std::vector<Vec2> got(image.size()), again(image.size());
    lens.undistort(image, got);
    lens.distort(truth, again);
    for (std::size_t i = 0; i < image.size(); ++i) {
        EXPECT_NEAR(got[i].x, truth[i].x, 5e-3) << i;
        EXPECT_NEAR(got[i].y, truth[i].y, 5e-3) << i;
        EXPECT_NEAR(again[i].x, image[i].x, 5e-3) << i;
        EXPECT_NEAR(again[i].y, image[i].y, 5e-3) << i;
    }
}

TEST(Lens, ReserveBoundsTheCalls) {
    OpenCvLens lens(rigLens());
    lens.reserve(2);
    std::vector<Vec2> in(3), out(3);
    EXPECT_THROW(lens.undistort(in, out), Error);
    LensConfig bad = rigLens();
    bad.fx = 0.0;
    EXPECT_THROW(OpenCvLens{bad}, Error);
}

// A short rig clip rendered through the issue's lens, tracked by the pipeline with the same
// lens and no profile: the undistorted markers sit on the truth the rig gives without a lens.
TEST(LensPipeline, TrackedRigMarkersMatchTheUndistortedTruth) {
    if (!fs::exists(rigDir() + "/rig.bin")) GTEST_SKIP() << "no rig at " << rigDir();
    RigSynthOptions o;
    o.rig_dir = rigDir();
    o.rest_frames = 8;
    o.ramp_frames = 4;
    o.hold_frames = 2;
    o.performance_seconds = 0.1;
    o.lens = {kK1, kK2, kP1, kP2, 0.0};
    RigSession session(defaultConfig().layout, o);
    RigSynthOptions o_ideal = o;
    o_ideal.lens = {};
    const RigSession ideal(defaultConfig().layout, o_ideal);
    const Layout& layout = session.layout();
    const std::size_t nm = layout.markers.size();

    OpenCvLens lens(rigLens());
    Pipeline pipeline(layout, defaultConfig().pipeline, &lens);
    Pipeline plain(layout, defaultConfig().pipeline);
    FrameResult result = pipeline.makeResult();
    FrameResult plain_result = plain.makeResult();
    const int frames = std::min(session.frameCount(), 30);
    std::vector<std::uint8_t> yuyv(static_cast<std::size_t>(o.width) * o.height * 2);
    std::vector<std::uint8_t> visible(nm);
    std::vector<float> w(layout.blendshapes.size());
    std::vector<Vec2> truth(nm), truth_ideal(nm);
    double se = 0.0, se_raw = 0.0, worst = 0.0;
    int n = 0;
    for (int f = 0; f < frames; ++f) {
        session.render(f, yuyv, visible);
        FrameView v;
        v.width = o.width;
        v.height = o.height;
        v.plane[0] = yuyv.data();
        v.stride[0] = o.width * 2;
        v.sequence = static_cast<std::uint64_t>(f);
        v.timestamp_ns = static_cast<std::int64_t>(f) * 16'666'667;
        pipeline.process(v, result);
        plain.process(v, plain_result);
        session.truth(f, w, truth);
        ideal.truth(f, w, truth_ideal);
        for (std::size_t i = 0; i < nm; ++i) {
            // The tracker works in the picture: with or without a lens it finds the same dots.
            EXPECT_EQ(result.markers[i].pos.x, plain_result.markers[i].pos.x);
            EXPECT_EQ(result.markers[i].pos.y, plain_result.markers[i].pos.y);
            if (result.markers[i].lost || visible[i] == 0) continue;
            const double dx = result.undistorted[i].pos.x - truth_ideal[i].x;
            const double dy = result.undistorted[i].pos.y - truth_ideal[i].y;
            se += dx * dx + dy * dy;
            worst = std::max(worst, std::hypot(dx, dy));
            se_raw += std::pow(result.markers[i].pos.x - truth_ideal[i].x, 2) +
                      std::pow(result.markers[i].pos.y - truth_ideal[i].y, 2);
            ++n;
        }
    }
    ASSERT_GT(n, frames * 30);
    const double rmse = std::sqrt(se / n);
    const double rmse_raw = std::sqrt(se_raw / n);
    std::printf(
        "lens clip: %d frames, %d markers; undistorted vs undistorted truth RMSE %.3f px "
        "(worst %.3f); the picture's positions vs it %.2f px\n",
        frames, n, rmse, worst, rmse_raw);
    EXPECT_LT(rmse, 0.5);
    EXPECT_LT(worst, 1.5);
    EXPECT_GT(rmse_raw, 2.0) << "the lens must matter for this test to mean something";
}

// Without a lens the pipeline is what it was: the undistorted observations are the tracked
// ones, bit for bit, and a pass-through lens changes no bit of any output.
class IdentityLens final : public Lens {
  public:
    void reserve(std::size_t) override {}
    void undistort(std::span<const Vec2> in, std::span<Vec2> out) override {
        std::copy(in.begin(), in.end(), out.begin());
    }
    void distort(std::span<const Vec2> in, std::span<Vec2> out) const override {
        std::copy(in.begin(), in.end(), out.begin());
    }
};

TEST(LensPipeline, WithoutALensNothingChanges) {
    const Config config = defaultConfig();
    SourceOptions so;
    so.layout = &config.layout;
    so.width = config.camera.width;
    so.height = config.camera.height;
    so.loop = false;
    auto source = openSource("demo:", so);
    IdentityLens identity;
    Pipeline plain(config.layout, config.pipeline);
    Pipeline hooked(config.layout, config.pipeline, &identity);
    FrameResult a = plain.makeResult();
    FrameResult b = hooked.makeResult();
    FrameView frame;
    for (int f = 0; f < 40 && source->read(frame) == ReadStatus::Ok; ++f) {
        plain.process(frame, a);
        hooked.process(frame, b);
        for (std::size_t i = 0; i < a.markers.size(); ++i) {
            EXPECT_EQ(a.undistorted[i].pos.x, a.markers[i].pos.x);
            EXPECT_EQ(a.undistorted[i].pos.y, a.markers[i].pos.y);
            EXPECT_EQ(a.undistorted[i].lost, a.markers[i].lost);
            EXPECT_EQ(a.smoothed[i].x, b.smoothed[i].x);
            EXPECT_EQ(a.smoothed[i].y, b.smoothed[i].y);
        }
        EXPECT_EQ(a.weights, b.weights);
    }
}

std::string captureLens(const std::vector<std::string>& args, int& code) {
    ::testing::internal::CaptureStdout();
    code = runCli(args);
    std::fflush(stdout);
    return ::testing::internal::GetCapturedStdout();
}

// `facebox lens` on a rendered checkerboard recovers the lens it was rendered through, and
// what it prints is a [camera.lens] the config reader takes.
TEST(LensCommand, RecoversTheRenderedLens) {
    const fs::path dir = freshDir("test_lens_board");
    std::ofstream(dir / "small.toml") << kSmallCameraConfig;
    ASSERT_EQ(runCli({"synth", "--checkerboard", "9x6", "--config", (dir / "small.toml").string(),
                      "--out", (dir / "b").string(), "--frames", "60", "--lens",
                      "-0.25,0.08,0.001,-0.001,0", "-q"}),
              0);
    int code = -1;
    const std::string out =
        captureLens({"lens", "--input", "yuyv:" + (dir / "b" / "frames.yuyv").string() + "@640x360",
                     "--board", "9x6", "--square", "20", "--every", "2", "-q"},
                    code);
    ASSERT_EQ(code, 0) << out;
    std::printf("%s", out.c_str());
    const auto rms_at = out.find("# RMS reprojection error: ");
    ASSERT_NE(rms_at, std::string::npos) << out;
    const double rms = std::atof(out.c_str() + rms_at + 26);
    EXPECT_LT(rms, 0.5);
    EXPECT_NE(out.find("px over 30 views"), std::string::npos) << out;
    const Config config = parseConfig(kSmallCameraConfig + out, "lens.toml");
    ASSERT_TRUE(config.camera.lens.has_value());
    const LensConfig& l = *config.camera.lens;
    const LensConfig truth = rigLens(640, 360);
    EXPECT_EQ(l.model, LensConfig::Model::Pinhole);
    EXPECT_NEAR(l.fx, truth.fx, 0.01 * truth.fx);
    EXPECT_NEAR(l.fy, truth.fy, 0.01 * truth.fy);
    EXPECT_NEAR(l.cx, truth.cx, 5.0);
    EXPECT_NEAR(l.cy, truth.cy, 5.0);
    EXPECT_NEAR(l.k1, kK1, 0.02);
    EXPECT_NEAR(l.k2, kK2, 0.05);
    EXPECT_NEAR(l.p1, kP1, 0.001);
    EXPECT_NEAR(l.p2, kP2, 0.001);
    // What matters in the end: the measured lens undistorts like the true one over the frame.
    OpenCvLens measured(l);
    OpenCvLens real(truth);
    const std::vector<Vec2> p = awkwardPoints(640.0F, 360.0F);
    measured.reserve(p.size());
    real.reserve(p.size());
    std::vector<Vec2> a(p.size()), b(p.size());
    measured.undistort(p, a);
    real.undistort(p, b);
    double worst = 0.0;
    for (std::size_t i = 0; i < p.size(); ++i) {
        worst = std::max(worst, static_cast<double>(std::hypot(a[i].x - b[i].x, a[i].y - b[i].y)));
    }
    std::printf(
        "measured vs true lens: undistorted points differ by at most %.2f px over the "
        "frame\n",
        worst);
    EXPECT_LT(worst, 3.0);
    fs::remove_all(dir);
}

TEST(LensCommand, ClearErrors) {
    const fs::path dir = freshDir("test_lens_errors");
    // No board at all: grey frames.
    {
        std::ofstream f(dir / "grey.yuyv", std::ios::binary);
        const std::string frame(static_cast<std::size_t>(320) * 240 * 2, '\x80');
        for (int i = 0; i < 4; ++i) f << frame;
    }
    const std::string grey = "yuyv:" + (dir / "grey.yuyv").string();
    try {
        runCli({"lens", "--input", grey, "--width", "320", "--height", "240", "--square", "20",
                "--every", "1", "-q"});
        ADD_FAILURE() << "no error";
    } catch (const Error& e) {
        EXPECT_NE(std::string(e.what()).find("no 9x6 board found in any of the 4 frames checked"),
                  std::string::npos)
            << e.what();
    }
    // Too few views: a board in 3 frames.
    ASSERT_EQ(runCli({"synth", "--checkerboard", "9x6", "--out", (dir / "b").string(), "--frames",
                      "3", "-q"}),
              0);
    try {
        runCli({"lens", "--input", "yuyv:" + (dir / "b" / "frames.yuyv").string() + "@1280x720",
                "--square", "20", "--every", "1", "-q"});
        ADD_FAILURE() << "no error";
    } catch (const Error& e) {
        EXPECT_NE(
            std::string(e.what()).find("found in only 3 of 3 frames checked; need at least 5"),
            std::string::npos)
            << e.what();
    }
    EXPECT_THROW(runCli({"lens", "--input", grey, "--square", "20", "--board", "9by6"}), Error);
    EXPECT_THROW(runCli({"lens", "--input", grey, "--square", "0"}), Error);
    EXPECT_THROW(runCli({"lens", "--input", grey, "--square", "20", "--model", "wide"}), Error);
    fs::remove_all(dir);
}

// `facebox synth --rig --lens` writes the matching [camera.lens] into its config (commented
// out with --lens-uncorrected): calibrate and replay then undistort.
TEST(LensCommand, RigSynthConfigCarriesTheLens) {
    if (!fs::exists(rigDir() + "/rig.bin")) GTEST_SKIP() << "no rig at " << rigDir();
    const fs::path dir = freshDir("test_lens_rig_config");
    for (const bool uncorrected : {false, true}) {
        std::vector<std::string> args = {"synth",
                                         "--rig",
                                         rigDir(),
                                         "--out",
                                         (dir / (uncorrected ? "u" : "c")).string(),
                                         "--rest-frames",
                                         "2",
                                         "--ramp-frames",
                                         "0",
                                         "--hold-frames",
                                         "1",
                                         "--seconds",
                                         "0.05",
                                         "--lens",
                                         "-0.25,0.08,0.001,-0.001,0",
                                         "-q"};
        if (uncorrected) args.emplace_back("--lens-uncorrected");
        ASSERT_EQ(runCli(args), 0);
        const Config c = loadConfig((dir / (uncorrected ? "u" : "c") / "facebox.toml").string());
        EXPECT_EQ(c.camera.lens.has_value(), !uncorrected);
        if (c.camera.lens) {
            EXPECT_NEAR(c.camera.lens->fx, rigLens().fx, 1e-3);
            EXPECT_EQ(c.camera.lens->k1, kK1);
            EXPECT_EQ(c.camera.lens->p2, kP2);
        }
    }
    fs::remove_all(dir);
}

}  // namespace
}  // namespace facebox
