// Tests of the synthetic session (hal/synth) and the demo: camera: determinism, ground truth
// consistent with the timeline, dots rendered exactly where the truth says, colour range,
// noise level, timeline shape (schedule, speech rhythm, opposing pairs).
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <complex>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "firmware-app/cli/commands.hpp"
#include "firmware-app/config/config.hpp"
#include "hal/demo_source.hpp"
#include "hal/frame_source.hpp"
#include "hal/synth/session.hpp"
#include "pipeline/chroma_key.hpp"
#include "test_frames.hpp"

namespace facebox {
namespace {

using testing::yuyvView;

const Config& shippedConfig() {
    static const Config config = loadConfig(FACEBOX_SOURCE_DIR "/config/facebox.toml");
    return config;
}

const Layout& shippedLayout() { return shippedConfig().layout; }

// Two markers, one group with an unknown name (random field), two blendshapes.
Layout tinyLayout() {
    Layout l;
    l.regions = {"face"};
    l.markers = {{"a", MarkerColor::Blue, {100.0F, 100.0F}, 24, 24, 0},
                 {"b", MarkerColor::Green, {180.0F, 120.0F}, 24, 24, 0}};
    l.groups = {{"wiggle", 0}};
    l.blendshapes = {{"jawOpen", 0, {1.0F, 0.0F}}, {"jawLeft", 0, {0.0F, 1.0F}}};
    return l;
}

struct Truth {
    std::vector<float> weights;
    std::vector<Vec2> markers;
};

Truth truthOf(const SynthSession& s, const Layout& l, int frame) {
    Truth t{std::vector<float>(l.blendshapes.size()), std::vector<Vec2>(l.markers.size())};
    s.truth(frame, t.weights, t.markers);
    return t;
}

std::vector<std::uint8_t> renderFrame(SynthSession& s, int frame) {
    std::vector<std::uint8_t> buf(static_cast<std::size_t>(s.options().width) * s.options().height * 2);
    s.render(frame, buf);
    return buf;
}

// Centroid of a colour's keyed weight around `at`, keyed by the pipeline's own keyWindow (so
// with its chroma siting). With a background image, the weight is the pixel's coverage by the
// dot: its colour's rise over the background divided by the full rise at the dot's centre
// (thresholds wide enough never to clamp, so both are linear in the chroma), and the centroid
// says where the renderer put the dot, even where the background changes under it. Without,
// it is the thesis key the tracker uses.
Vec2 keyedCentroid(const std::vector<std::uint8_t>& yuyv, const std::vector<std::uint8_t>* background,
                   int width, int height, Vec2 at, MarkerColor color, int half) {
    const ChromaKey key = background != nullptr ? makeChromaKey(color, -2.0F, 2.0F)
                                                : makeChromaKey(color, 0.10F, 0.50F);
    const int cx = static_cast<int>(std::lround(at.x));
    const int cy = static_cast<int>(std::lround(at.y));
    const Rect window{cx - half, cy - half, cx + half + 1, cy + half + 1};
    const int n = window.width();
    std::vector<float> w(static_cast<std::size_t>(n) * n), bg(w.size(), 0.0F);
    keyWindow(yuyvView(yuyv, width, height), window, key, w.data(), n);
    if (background != nullptr) keyWindow(yuyvView(*background, width, height), window, key, bg.data(), n);
    const std::size_t centre = static_cast<std::size_t>(half) * n + half;
    double mass = 0.0, sx = 0.0, sy = 0.0;
    for (int r = 0; r < n; ++r) {
        for (int c = 0; c < n; ++c) {
            const std::size_t i = static_cast<std::size_t>(r) * n + c;
            const double v = background != nullptr ? (w[i] - bg[i]) / (w[centre] - bg[i]) : w[i];
            mass += v;
            sx += v * (window.x0 + c);
            sy += v * (window.y0 + r);
        }
    }
    return {static_cast<float>(sx / mass), static_cast<float>(sy / mass)};
}

TEST(Synth, SameSeedSameSessionOtherSeedOther) {
    const Layout& l = shippedLayout();
    SynthOptions o;
    o.performance_frames = 120;
    SynthSession a(l, o), b(l, o);
    o.seed = 2;
    SynthSession c(l, o);
    const int f = a.schedule().performance_start + 90;
    const Truth ta = truthOf(a, l, f), tb = truthOf(b, l, f), tc = truthOf(c, l, f);
    EXPECT_EQ(ta.weights, tb.weights);
    for (std::size_t m = 0; m < l.markers.size(); ++m) {
        EXPECT_EQ(ta.markers[m].x, tb.markers[m].x);
        EXPECT_EQ(ta.markers[m].y, tb.markers[m].y);
    }
    EXPECT_NE(ta.weights, tc.weights);
    EXPECT_EQ(renderFrame(a, f), renderFrame(b, f));
    EXPECT_NE(renderFrame(a, f), renderFrame(c, f));
    EXPECT_NE(renderFrame(a, f), renderFrame(a, f + 1)) << "noise must change from frame to frame";
}

TEST(Synth, TruthIsRestAtZeroWeightsAndPosesFollowTheSchedule) {
    const Layout& l = shippedLayout();
    SynthOptions o;
    o.performance_frames = 0;
    SynthSession shaky(l, o);
    const double shake = o.shake_px;
    o.shake_px = 0.0;
    SynthSession still(l, o);
    for (int f = 0; f < o.rest_frames; ++f) {
        const Truth t = truthOf(shaky, l, f), s = truthOf(still, l, f);
        for (const float w : t.weights) ASSERT_EQ(w, 0.0F);
        for (std::size_t m = 0; m < l.markers.size(); ++m) {
            EXPECT_EQ(s.markers[m].x, l.markers[m].at.x);
            EXPECT_EQ(s.markers[m].y, l.markers[m].at.y);
            EXPECT_LE(std::hypot(t.markers[m].x - l.markers[m].at.x, t.markers[m].y - l.markers[m].at.y),
                      2.0 * shake + 1e-3);
        }
    }
    // During each hold exactly the group's blendshapes are at 1, and something moves.
    for (std::size_t g = 0; g < l.groups.size(); ++g) {
        const FrameRange r = still.schedule().groups[g];
        for (int f = r.first; f <= r.last; ++f) {
            const Truth t = truthOf(still, l, f);
            float moved = 0.0F;
            for (std::size_t j = 0; j < l.blendshapes.size(); ++j) {
                ASSERT_EQ(t.weights[j], l.blendshapes[j].group == static_cast<int>(g) ? 1.0F : 0.0F)
                    << l.groups[g].name << " frame " << f;
            }
            for (std::size_t m = 0; m < l.markers.size(); ++m) {
                moved = std::max(moved, std::hypot(t.markers[m].x - l.markers[m].at.x,
                                                   t.markers[m].y - l.markers[m].at.y));
            }
            EXPECT_GT(moved, 3.0F) << l.groups[g].name;
        }
    }
}

TEST(Synth, ScheduleRangesAreConsistent) {
    const Layout& l = shippedLayout();
    SynthOptions o;
    o.performance_frames = 50;
    SynthSession s(l, o);
    const SynthSchedule& sc = s.schedule();
    ASSERT_EQ(sc.groups.size(), l.groups.size());
    EXPECT_GE(sc.rest.first, 0);
    EXPECT_LE(sc.rest.first, sc.rest.last);
    EXPECT_LT(sc.rest.last, o.rest_frames);
    int previous = sc.rest.last;
    for (const FrameRange& r : sc.groups) {
        EXPECT_GT(r.first, previous);
        EXPECT_LE(r.first, r.last);
        EXPECT_GE(r.last - r.first + 1, o.hold_frames - 3);
        previous = r.last;
    }
    EXPECT_LT(previous, sc.performance_start);
    EXPECT_EQ(sc.performance_start, SynthSession::calibrationLength(l, o));
    EXPECT_EQ(sc.total_frames, sc.performance_start + o.performance_frames);
    EXPECT_EQ(s.frameCount(), sc.total_frames);
}

// Worst centroid error over a few frames (rest, two poses, performance) at noise 0.
double worstCentroidError(bool linear) {
    const Layout& l = shippedLayout();
    SynthOptions o;
    o.noise_sigma = 0.0;
    o.performance_frames = 60;
    SynthSession s(l, o);
    std::vector<std::uint8_t> background(static_cast<std::size_t>(o.width) * o.height * 2);
    const std::vector<Vec2> nowhere(l.markers.size(), Vec2{-100.0F, -100.0F});
    s.renderMarkers(nowhere, 0, background);
    const std::vector<int> frames = {3, s.schedule().groups[2].first, s.schedule().groups[5].first,
                                     s.schedule().performance_start + 45};
    double worst = 0.0;
    for (const int f : frames) {
        const Truth t = truthOf(s, l, f);
        const std::vector<std::uint8_t> img = renderFrame(s, f);
        for (std::size_t m = 0; m < l.markers.size(); ++m) {
            const Vec2 c = keyedCentroid(img, linear ? &background : nullptr, o.width, o.height,
                                         t.markers[m], l.markers[m].color, 9);
            const double err = std::hypot(c.x - t.markers[m].x, c.y - t.markers[m].y);
            worst = std::max(worst, err);
            if (linear) {
                EXPECT_LT(err, 0.1) << l.markers[m].name << " frame " << f << ": centroid (" << c.x
                                    << ", " << c.y << ") truth (" << t.markers[m].x << ", "
                                    << t.markers[m].y << ")";
            }
        }
    }
    return worst;
}

TEST(Synth, DotsAreRenderedAtTheTruthCentres) {
    const double worst = worstCentroidError(true);
    RecordProperty("worst_centroid_error_px", std::to_string(worst));
    std::printf("linear chroma centroid: worst error %.3f px\n", worst);
}

// The thesis key (thresholds 0.10 / 0.50) saturates well inside a dot and is clamped, so its
// centroid is not exactly linear in coverage: within a tenth or two, not exact. Documented here
// so tracker tests know what to expect from synthetic frames.
TEST(Synth, TrackerKeyCentroidIsWithinAFewTenths) {
    const double worst = worstCentroidError(false);
    RecordProperty("worst_thesis_key_centroid_error_px", std::to_string(worst));
    std::printf("thesis-key centroid (0.10/0.50): worst error %.3f px\n", worst);
    EXPECT_LT(worst, 0.2);
}

TEST(Synth, DotsCutByTheFrameEdgeAreClipped) {
    const Layout l = tinyLayout();
    SynthOptions o;
    o.width = 320;
    o.height = 240;
    o.performance_frames = 1;
    SynthSession s(l, o);
    std::vector<std::uint8_t> img(320 * 240 * 2);
    for (const auto& c : {std::vector<Vec2>{{0.5F, 0.5F}, {319.4F, 239.6F}},
                          std::vector<Vec2>{{-3.0F, 120.0F}, {160.0F, 243.0F}},
                          std::vector<Vec2>{{-500.0F, -500.0F}, {1e6F, 1e6F}}}) {
        s.renderMarkers(c, 0, img);
    }
    std::vector<std::uint8_t> none(img.size());
    s.renderMarkers(std::vector<Vec2>{{-500.0F, -500.0F}, {1e6F, 1e6F}}, 0, none);
    s.renderMarkers(std::vector<Vec2>{{0.5F, 0.5F}, {319.4F, 239.6F}}, 0, img);
    // The corner is dark (vignette), so the dot is dim, but it is there.
    const ChromaKey blue = makeChromaKey(MarkerColor::Blue, -2.0F, 2.0F);
    EXPECT_GT(keyWeight(blue, img[1], img[3]), keyWeight(blue, none[1], none[3]) + 0.02F);
    EXPECT_EQ(std::vector<std::uint8_t>(img.begin() + 20000, img.end() - 20000),
              std::vector<std::uint8_t>(none.begin() + 20000, none.end() - 20000));
}

TEST(Synth, NoiselessFramesStayInLimitedRange) {
    const Layout& l = shippedLayout();
    SynthOptions o;
    o.noise_sigma = 0.0;
    o.performance_frames = 10;
    SynthSession s(l, o);
    const std::vector<std::uint8_t> img = renderFrame(s, s.schedule().groups[5].first);
    for (std::size_t i = 0; i < img.size(); ++i) {
        const bool luma = i % 2 == 0;
        ASSERT_GE(img[i], 16) << "byte " << i;
        ASSERT_LE(img[i], luma ? 235 : 240) << "byte " << i;
    }
}

TEST(Synth, NoiseHasTheRequestedSigma) {
    const Layout& l = shippedLayout();
    SynthOptions o;
    o.performance_frames = 10;
    o.noise_sigma = 0.0;
    SynthSession clean(l, o);
    o.noise_sigma = 3.0;
    SynthSession noisy(l, o);
    for (const int f : {0, 7}) {
        const std::vector<std::uint8_t> a = renderFrame(clean, f), b = renderFrame(noisy, f);
        double sum = 0.0, sum2 = 0.0;
        for (std::size_t i = 0; i < a.size(); ++i) {
            const double d = static_cast<double>(b[i]) - a[i];
            sum += d;
            sum2 += d * d;
        }
        const double n = static_cast<double>(a.size());
        const double mean = sum / n;
        EXPECT_NEAR(mean, 0.0, 0.02);
        EXPECT_NEAR(std::sqrt(sum2 / n - mean * mean), 3.0, 0.08);
    }
}

std::vector<float> performanceTrack(const SynthSession& s, const Layout& l, int j) {
    std::vector<float> track;
    for (int f = s.schedule().performance_start; f < s.frameCount(); ++f) {
        track.push_back(truthOf(s, l, f).weights[j]);
    }
    return track;
}

TEST(Synth, PerformanceWeightsAreInRangeMostlySmallSometimesStrong) {
    const Layout& l = shippedLayout();
    SynthOptions o;
    o.performance_frames = 1800;
    SynthSession s(l, o);
    std::vector<float> all;
    for (std::size_t j = 0; j < l.blendshapes.size(); ++j) {
        const std::vector<float> t = performanceTrack(s, l, static_cast<int>(j));
        for (const float w : t) {
            ASSERT_GE(w, 0.0F);
            ASSERT_LE(w, 1.0F);
        }
        all.insert(all.end(), t.begin(), t.end());
    }
    std::sort(all.begin(), all.end());
    EXPECT_LT(all[all.size() / 2], 0.15F) << "median weight";
    EXPECT_GT(all[all.size() * 995 / 1000], 0.5F) << "99.5th percentile";
}

TEST(Synth, JawOpenTalksAtAboutThreeHertz) {
    const Layout& l = shippedLayout();
    SynthOptions o;
    o.performance_frames = 1800;  // 60 s: 1/60 Hz resolution
    SynthSession s(l, o);
    std::vector<float> jaw = performanceTrack(s, l, l.blendshapeIndex("jawOpen"));
    double mean = 0.0;
    for (const float w : jaw) mean += w;
    mean /= static_cast<double>(jaw.size());
    const double n = static_cast<double>(jaw.size());
    double best = 0.0, best_hz = 0.0;
    for (double hz = 1.0; hz <= 8.0; hz += 1.0 / 60.0) {
        std::complex<double> acc;
        for (std::size_t i = 0; i < jaw.size(); ++i) {
            acc += (jaw[i] - mean) * std::polar(1.0, -6.283185307179586 * hz * static_cast<double>(i) / o.fps);
        }
        if (std::abs(acc) / n > best) {
            best = std::abs(acc) / n;
            best_hz = hz;
        }
    }
    EXPECT_NEAR(best_hz, 3.0, 0.4);
}

TEST(Synth, OpposingPairsNeverActTogether) {
    const Layout& l = shippedLayout();
    SynthOptions o;
    o.performance_frames = 1800;
    SynthSession s(l, o);
    for (const auto& [a, b] : {std::pair{"jawLeft", "jawRight"}, std::pair{"mouthLeft", "mouthRight"}}) {
        const auto ta = performanceTrack(s, l, l.blendshapeIndex(a));
        const auto tb = performanceTrack(s, l, l.blendshapeIndex(b));
        float peak = 0.0F;
        for (std::size_t i = 0; i < ta.size(); ++i) {
            ASSERT_FALSE(ta[i] > 0.05F && tb[i] > 0.05F) << a << "/" << b << " at performance frame " << i;
            peak = std::max({peak, ta[i], tb[i]});
        }
        EXPECT_GT(peak, 0.2F) << a << "/" << b << " never move";
    }
}

TEST(Synth, AnyGroupNameGetsASmoothDeterministicField) {
    const Layout l = tinyLayout();
    SynthOptions o;
    o.width = 320;
    o.height = 240;
    o.performance_frames = 30;
    o.shake_px = 0.0;
    SynthSession a(l, o), b(l, o);
    const int hold = a.schedule().groups[0].first;
    const Truth ta = truthOf(a, l, hold), tb = truthOf(b, l, hold);
    for (std::size_t m = 0; m < 2; ++m) {
        const float moved = std::hypot(ta.markers[m].x - l.markers[m].at.x, ta.markers[m].y - l.markers[m].at.y);
        EXPECT_GT(moved, 0.5F) << l.markers[m].name;
        EXPECT_LT(moved, 16.0F) << l.markers[m].name;
        EXPECT_EQ(ta.markers[m].x, tb.markers[m].x);
    }
}

TEST(Synth, RejectsBadOptions) {
    SynthOptions o;
    o.width = 641;
    EXPECT_THROW(SynthSession(tinyLayout(), o), Error);
    o = SynthOptions{};
    o.fps = 0.0;
    EXPECT_THROW(SynthSession(tinyLayout(), o), Error);
}

SourceOptions demoOptions(const Layout& l, bool loop, bool realtime) {
    SourceOptions s;
    s.layout = &l;
    s.width = 320;
    s.height = 240;
    s.fps = 100.0;
    s.loop = loop;
    s.realtime = realtime;
    return s;
}

SynthOptions shortSynth() {
    SynthOptions o;
    o.width = 320;
    o.height = 240;
    o.fps = 100.0;
    o.rest_frames = 3;
    o.ramp_frames = 1;
    o.hold_frames = 2;
    o.performance_frames = 2;
    return o;
}

TEST(DemoSource, LoopsWithIncreasingSequenceAndTimestamps) {
    const Layout l = tinyLayout();
    DemoSource source(demoOptions(l, true, false), shortSynth());
    const int n = source.session().frameCount();
    EXPECT_EQ(source.info().frames, -1);
    EXPECT_EQ(source.info().width, 320);
    std::vector<std::uint8_t> first;
    FrameView f;
    for (int i = 0; i < 2 * n + 1; ++i) {
        ASSERT_EQ(source.read(f), ReadStatus::Ok);
        EXPECT_EQ(f.sequence, static_cast<std::uint64_t>(i));
        EXPECT_EQ(f.timestamp_ns, static_cast<std::int64_t>(i * 10'000'000LL));
        EXPECT_EQ(source.lastSessionFrame(), i % n);
        const std::vector<std::uint8_t> bytes(f.plane[0], f.plane[0] + 320 * 240 * 2);
        if (i == 0) first = bytes;
        if (i == n) {
            EXPECT_EQ(bytes, first) << "the timeline restarts";
        }
    }
}

TEST(DemoSource, OneShotEndsAfterTheSession) {
    const Layout l = tinyLayout();
    DemoSource source(demoOptions(l, false, false), shortSynth());
    const int n = source.session().frameCount();
    EXPECT_EQ(source.info().frames, n);
    FrameView f;
    for (int i = 0; i < n; ++i) ASSERT_EQ(source.read(f), ReadStatus::Ok);
    EXPECT_EQ(source.read(f), ReadStatus::End);
    EXPECT_EQ(demoSession(source), &source.session());
}

TEST(DemoSource, RealtimePacesFramesAtTheRate) {
    const Layout l = tinyLayout();
    DemoSource source(demoOptions(l, true, true), shortSynth());  // 100 fps
    FrameView f;
    const auto start = std::chrono::steady_clock::now();
    std::int64_t first_stamp = 0;
    std::int64_t last_stamp = 0;
    for (int i = 0; i < 6; ++i) {
        ASSERT_EQ(source.read(f), ReadStatus::Ok);
        if (i == 0) first_stamp = f.timestamp_ns;
        if (i > 0) {
            EXPECT_GE(f.timestamp_ns - last_stamp, 10'000'000) << "frame " << i;
        }
        last_stamp = f.timestamp_ns;
    }
    const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    EXPECT_GE(elapsed, 0.049);  // frames 1..5 are due 10 ms apart
    const std::int64_t span = f.timestamp_ns - first_stamp;
    // A read more than two periods late restarts the clock (the next test), and that needs the
    // five reads to take 20 ms longer than their 50: on a loaded machine (tests run in parallel)
    // it can happen, and then the stamps span more than 50 ms but never more than the wall clock.
    if (elapsed < 0.070) {
        EXPECT_EQ(span, 50'000'000);
    } else {
        EXPECT_GE(span, 50'000'000);
        EXPECT_LE(static_cast<double>(span) * 1e-9, elapsed + 0.001);
    }
}

// A consumer that stalls gets the frame due now, not a burst of the frames it missed, and the
// stamps jump by the stall (a camera would have dropped those frames) and then keep the rate.
TEST(DemoSource, AStalledConsumerRestartsTheClockInsteadOfBursting) {
    const Layout l = tinyLayout();
    DemoSource source(demoOptions(l, true, true), shortSynth());  // 100 fps
    FrameView f;
    ASSERT_EQ(source.read(f), ReadStatus::Ok);
    const std::int64_t first = f.timestamp_ns;
    std::this_thread::sleep_for(std::chrono::milliseconds(120));
    ASSERT_EQ(source.read(f), ReadStatus::Ok);
    const std::int64_t after_stall = f.timestamp_ns;
    EXPECT_GE(after_stall - first, 110'000'000) << "the stamp follows the wall clock over the stall";
    const auto start = std::chrono::steady_clock::now();
    for (int i = 0; i < 3; ++i) ASSERT_EQ(source.read(f), ReadStatus::Ok);
    const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    EXPECT_GE(elapsed, 0.020) << "three more frames are paced (30 ms less one render): no burst";
    EXPECT_GE(f.timestamp_ns - after_stall, 30'000'000);
    EXPECT_EQ(f.sequence, 4U) << "sequence counts frames handed out, not frames missed";
}

TEST(DemoSource, OpenSourceMakesADemoCamera) {
    const Config& c = shippedConfig();
    SourceOptions s;
    s.layout = &c.layout;
    s.loop = false;
    auto source = openSource("demo:", s);
    ASSERT_NE(demoSession(*source), nullptr);
    EXPECT_EQ(source->info().width, 1280);
    EXPECT_EQ(source->info().frames, demoSession(*source)->frameCount());
}

// `facebox synth` on a small config: every file written and consistent; bad input is an Error.
const char* const kSmallConfig = R"(
[camera]
source = "v4l2:/dev/video0"
width = 320
height = 240
[[marker]]
name = "a"
color = "blue"
at = [120.0, 100.0]
region = "face"
[[marker]]
name = "b"
color = "green"
at = [200.0, 140.0]
region = "face"
[[group]]
name = "jaw_open"
region = "face"
[[group]]
name = "wiggle"
region = "face"
[[blendshape]]
name = "jawOpen"
group = "jaw_open"
[[blendshape]]
name = "mouthClose"
group = "wiggle"
)";

std::string slurp(const std::filesystem::path& p) {
    std::ifstream in(p, std::ios::binary);
    std::ostringstream s;
    s << in.rdbuf();
    return s.str();
}

int runCli(const std::vector<std::string>& args) {
    CLI::App app;
    int code = -1;
    addSynthCommand(app, code);
    std::vector<const char*> argv = {"facebox"};
    for (const std::string& a : args) argv.push_back(a.c_str());
    app.parse(static_cast<int>(argv.size()), argv.data());
    return code;
}

TEST(SynthCommand, WritesASessionWithGroundTruth) {
    const std::filesystem::path dir = std::filesystem::path(FACEBOX_BINARY_DIR) / "test_synth_cmd";
    std::filesystem::remove_all(dir);
    std::filesystem::create_directories(dir);
    const std::string config = (dir / "in.toml").string();
    std::ofstream(config) << kSmallConfig;
    const std::string out = (dir / "out").string();
    ASSERT_EQ(runCli({"synth", "--out", out, "--frames", "120", "--seed", "7", "--config", config, "-q"}), 0);
    EXPECT_EQ(std::filesystem::file_size(dir / "out" / "frames.yuyv"), 120U * 320 * 240 * 2);
    const Config written = loadConfig((dir / "out" / "facebox.toml").string());
    EXPECT_EQ(written.camera.source, "yuyv:frames.yuyv@320x240");
    EXPECT_EQ(written.layout.markers.size(), 2U);
    // 30 rest + 2 groups x 40 = 110 calibration frames; holds trimmed 2 / 1 frames.
    EXPECT_EQ(slurp(dir / "out" / "calibration.txt"),
              "--rest 2-28\n--pose jaw_open=42-58\n--pose wiggle=82-98\n");
    const std::string weights = slurp(dir / "out" / "truth_weights.csv");
    EXPECT_EQ(weights.rfind("frame,time_s,jawOpen,mouthClose\n0,0.000000,", 0), 0U);
    EXPECT_EQ(std::count(weights.begin(), weights.end(), '\n'), 121);
    const std::string markers = slurp(dir / "out" / "truth_markers.csv");
    EXPECT_EQ(markers.rfind("frame,time_s,a_x,a_y,b_x,b_y\n", 0), 0U);
    EXPECT_NE(slurp(dir / "out" / "session.json").find("\"performance_start\": 110"), std::string::npos);
    const std::string eyes = slurp(dir / "out" / "truth_eyes.csv");
    EXPECT_EQ(eyes.rfind("frame,time_s,eyeBlinkLeft,eyeLookDownLeft,eyeLookInLeft,", 0), 0U);
    EXPECT_NE(eyes.find(",eyeWideRight,leftEyeYaw,leftEyePitch,rightEyeYaw,rightEyePitch,left_pupil_x,"),
              std::string::npos);
    EXPECT_EQ(std::count(eyes.begin(), eyes.end(), '\n'), 121);

    EXPECT_THROW(runCli({"synth", "--out", out, "--frames", "100", "--config", config}), Error);
    try {
        runCli({"synth", "--out", out, "--frames", "100", "--config", config});
    } catch (const Error& e) {
        EXPECT_NE(std::string(e.what()).find("at least 110"), std::string::npos) << e.what();
    }
    EXPECT_THROW(runCli({"synth", "--out", out, "--noise", "loud", "--config", config}), Error);
    EXPECT_THROW(runCli({"synth", "--out", out, "--frames", "12x", "--config", config}), Error);
    EXPECT_THROW(runCli({"synth", "--out", config + "/sub", "--config", config}), Error);
    std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace facebox
