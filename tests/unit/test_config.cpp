// Config parsing (firmware-app/config/config.cpp): a full config lands in the right fields, and
// every validation error names the file, the exact line and the key.
#include <gtest/gtest.h>

#include <chrono>

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "firmware-app/config/config.hpp"

namespace facebox {
namespace {

namespace fs = std::filesystem;

// Every table and key, none at its default value.
constexpr const char* kFullConfig = R"([camera]
source = "v4l2:/dev/video2"
width = 640
height = 480
fps = 60
pixel_format = "MJPG"
[camera.controls]
white_balance_automatic = 0
focus_automatic_continuous = false
exposure_time_absolute = 150

[tracking]
threshold_low = 0.2
threshold_high = 0.6
key = "window-luma"
key_reference_luma = 0.45
prediction = "velocity"
min_mass = 5.5
iterations = 3
reacquire_scale = 4

[smoothing]
filter = "one_euro"
samples = 6
min_cutoff_hz = 1.5
beta = 0.02
d_cutoff_hz = 2.0

[solver]
regularization = 0.01

[calibration]
capture_frames = 20
profile_dir = "/tmp/profiles"

[[marker]]
name = "brow_l_1"
color = "green"
at = [100.5, 50]
window = [30, 20]
region = "upper"

[[marker]]
name = "jaw_1"
color = "blue"
at = [320.0, 400.0]
region = "lower"

[[marker]]
name = "brow_r_1"
color = "green"
at = [200.0, 50.0]
region = "upper"

[[group]]
name = "brows_up"
region = "upper"

[[group]]
name = "jaw_open"
region = "lower"

[[blendshape]]
name = "browInnerUp"
group = "brows_up"

[[blendshape]]
name = "browOuterUpLeft"
group = "brows_up"
influence = { brow_l_1 = 0.5 }

[[blendshape]]
name = "jawOpen"
group = "jaw_open"

[http]
listen = "127.0.0.1:9090"
token = "s3cret"
preview_fps = 10
preview_width = 320

[[output]]
type = "vmc"
target = "192.168.1.20:39539"
names = "pascal"

[[output]]
type = "osc"
target = "localhost:9000"
names = "underscore"
prefix = "/face"

[[output]]
type = "livelink"
target = "10.0.0.5:11111"
subject = "Actor1"
mirror = true

[gpio]
chip = "gpiochip4"
rest_line = 5
pose_line = 6
record_line = 13
led_line = 19
active_low = false
debounce_ms = 50

[recording]
dir = "/tmp/takes"
)";

// Appended after a snippet under test, so the snippet's own lines are numbered from 1.
constexpr const char* kMinimalLayout = R"(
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

std::string withLayout(const std::string& snippet) {
    return snippet + kMinimalLayout;
}

std::string errorOf(const std::string& text) {
    try {
        parseConfig(text, "t.toml");
    } catch (const ConfigError& e) {
        return e.what();
    }
    return "(no error)";
}

TEST(FullConfig, CameraAndStages) {
    const Config c = parseConfig(kFullConfig, "full.toml");
    EXPECT_EQ(c.path, "full.toml");
    EXPECT_EQ(c.camera.source, "v4l2:/dev/video2");
    EXPECT_EQ(c.camera.width, 640);
    EXPECT_EQ(c.camera.height, 480);
    EXPECT_DOUBLE_EQ(c.camera.fps, 60.0);
    EXPECT_EQ(c.camera.pixel_format, "MJPG");
    ASSERT_EQ(c.camera.controls.size(), 3U);  // file order, booleans as 0/1
    EXPECT_EQ(c.camera.controls[0],
              std::make_pair(std::string("white_balance_automatic"), std::int64_t{0}));
    EXPECT_EQ(c.camera.controls[1],
              std::make_pair(std::string("focus_automatic_continuous"), std::int64_t{0}));
    EXPECT_EQ(c.camera.controls[2],
              std::make_pair(std::string("exposure_time_absolute"), std::int64_t{150}));
    EXPECT_EQ(c.camera.controls_line, 7);

    const TrackingParams& t = c.pipeline.tracking;
    EXPECT_FLOAT_EQ(t.threshold_low, 0.2F);
    EXPECT_FLOAT_EQ(t.threshold_high, 0.6F);
    EXPECT_EQ(t.key, KeyMode::WindowLuma);
    EXPECT_FLOAT_EQ(t.key_reference_luma, 0.45F);
    EXPECT_EQ(t.prediction, Prediction::Velocity);
    EXPECT_FLOAT_EQ(t.min_mass, 5.5F);
    EXPECT_EQ(t.iterations, 3);
    EXPECT_FLOAT_EQ(t.reacquire_scale, 4.0F);
    const SmoothingParams& s = c.pipeline.smoothing;
    EXPECT_EQ(s.filter, SmoothingFilter::OneEuro);
    EXPECT_EQ(s.samples, 6);
    EXPECT_DOUBLE_EQ(s.min_cutoff_hz, 1.5);
    EXPECT_DOUBLE_EQ(s.beta, 0.02);
    EXPECT_DOUBLE_EQ(s.d_cutoff_hz, 2.0);
    EXPECT_DOUBLE_EQ(c.pipeline.solver.regularization, 0.01);
    EXPECT_EQ(c.calibration.capture_frames, 20);
    EXPECT_EQ(c.calibration.profile_dir, "/tmp/profiles");
}

TEST(FullConfig, Layout) {
    const Layout l = parseConfig(kFullConfig, "full.toml").layout;
    EXPECT_EQ(l.regions, (std::vector<std::string>{"upper", "lower"}));  // first appearance
    ASSERT_EQ(l.markers.size(), 3U);
    EXPECT_EQ(l.markers[0].name, "brow_l_1");
    EXPECT_EQ(l.markers[0].color, MarkerColor::Green);
    EXPECT_FLOAT_EQ(l.markers[0].at.x, 100.5F);
    EXPECT_FLOAT_EQ(l.markers[0].at.y, 50.0F);
    EXPECT_EQ(l.markers[0].window_w, 30);
    EXPECT_EQ(l.markers[0].window_h, 20);
    EXPECT_EQ(l.markers[0].region, 0);
    EXPECT_EQ(l.markers[1].name, "jaw_1");
    EXPECT_EQ(l.markers[1].color, MarkerColor::Blue);
    EXPECT_EQ(l.markers[1].window_w, 28);  // default
    EXPECT_EQ(l.markers[1].window_h, 28);
    EXPECT_EQ(l.markers[1].region, 1);
    EXPECT_EQ(l.markers[2].region, 0);
    ASSERT_EQ(l.groups.size(), 2U);
    EXPECT_EQ(l.groups[0].name, "brows_up");
    EXPECT_EQ(l.groups[0].region, 0);
    EXPECT_EQ(l.groups[1].name, "jaw_open");
    EXPECT_EQ(l.groups[1].region, 1);
    ASSERT_EQ(l.blendshapes.size(), 3U);
    EXPECT_EQ(l.blendshapes[0].name, "browInnerUp");
    EXPECT_EQ(l.blendshapes[0].group, 0);
    // Influence omitted: 1 on the group's region, 0 elsewhere; given: listed markers only.
    EXPECT_EQ(l.blendshapes[0].influence, (std::vector<float>{1.0F, 0.0F, 1.0F}));
    EXPECT_EQ(l.blendshapes[1].influence, (std::vector<float>{0.5F, 0.0F, 0.0F}));
    EXPECT_EQ(l.blendshapes[2].name, "jawOpen");
    EXPECT_EQ(l.blendshapes[2].group, 1);
    EXPECT_EQ(l.blendshapes[2].influence, (std::vector<float>{0.0F, 1.0F, 0.0F}));
}

TEST(FullConfig, NetworkButtonsRecording) {
    const Config c = parseConfig(kFullConfig, "full.toml");
    EXPECT_EQ(c.http.listen, "127.0.0.1:9090");
    EXPECT_EQ(c.http.token, "s3cret");
    EXPECT_EQ(c.http.preview_fps, 10);
    EXPECT_EQ(c.http.preview_width, 320);
    ASSERT_EQ(c.outputs.size(), 3U);
    EXPECT_EQ(c.outputs[0].type, OutputType::Vmc);
    EXPECT_EQ(c.outputs[0].target, "192.168.1.20:39539");
    EXPECT_EQ(c.outputs[0].names, NameStyle::Pascal);
    EXPECT_EQ(c.outputs[0].line, 82);
    EXPECT_EQ(c.outputs[1].type, OutputType::Osc);
    EXPECT_EQ(c.outputs[1].names, NameStyle::Underscore);
    EXPECT_EQ(c.outputs[1].prefix, "/face");
    EXPECT_EQ(c.outputs[2].type, OutputType::LiveLink);
    EXPECT_EQ(c.outputs[2].subject, "Actor1");
    EXPECT_TRUE(c.outputs[2].mirror);
    ASSERT_TRUE(c.gpio.has_value());
    EXPECT_EQ(c.gpio->chip, "gpiochip4");
    EXPECT_EQ(c.gpio->rest_line, 5);
    EXPECT_EQ(c.gpio->pose_line, 6);
    EXPECT_EQ(c.gpio->record_line, 13);
    EXPECT_EQ(c.gpio->led_line, 19);
    EXPECT_FALSE(c.gpio->active_low);
    EXPECT_EQ(c.gpio->debounce_ms, 50);
    EXPECT_EQ(c.recording.dir, "/tmp/takes");
}

TEST(Config, DefaultsWhenTablesAreAbsent) {
    const Config c = parseConfig(kMinimalLayout, "min.toml");
    const Config defaults;
    EXPECT_EQ(c.camera.source, defaults.camera.source);
    EXPECT_EQ(c.camera.width, 1280);
    EXPECT_EQ(c.camera.height, 720);
    EXPECT_DOUBLE_EQ(c.camera.fps, 30.0);
    EXPECT_EQ(c.camera.pixel_format, "YUYV");
    EXPECT_TRUE(c.camera.controls.empty());
    EXPECT_FLOAT_EQ(c.pipeline.tracking.threshold_low, 0.10F);
    EXPECT_FLOAT_EQ(c.pipeline.tracking.threshold_high, 0.50F);
    EXPECT_EQ(c.pipeline.tracking.prediction, Prediction::Acceleration);
    EXPECT_EQ(c.pipeline.tracking.key, KeyMode::Chroma);
    EXPECT_FLOAT_EQ(c.pipeline.tracking.key_reference_luma, 0.5F);
    EXPECT_EQ(c.pipeline.smoothing.filter, SmoothingFilter::MovingAverage);
    EXPECT_EQ(c.pipeline.smoothing.samples, 4);
    EXPECT_EQ(c.calibration.capture_frames, 15);
    EXPECT_EQ(c.http.listen, "0.0.0.0:8080");
    EXPECT_TRUE(c.outputs.empty());
    EXPECT_FALSE(c.gpio.has_value());  // no [gpio]: no buttons
    EXPECT_EQ(c.recording.dir, "/var/lib/facebox/takes");
    EXPECT_EQ(c.layout.markers[0].window_w, 28);
}

TEST(Config, EmptyGpioTableMeansDefaultButtons) {
    const Config c = parseConfig(withLayout("[gpio]\n"), "t.toml");
    ASSERT_TRUE(c.gpio.has_value());
    EXPECT_EQ(c.gpio->chip, "gpiochip0");
    EXPECT_EQ(c.gpio->rest_line, 17);
    EXPECT_TRUE(c.gpio->active_low);
}

TEST(Config, OutputDefaults) {
    const Config c =
        parseConfig(withLayout("[[output]]\ntype = \"osc\"\ntarget = \"h:1\"\n"
                               "[[output]]\ntype = \"livelink\"\ntarget = \"[::1]:11111\"\n"),
                    "t.toml");
    ASSERT_EQ(c.outputs.size(), 2U);
    EXPECT_EQ(c.outputs[0].names, NameStyle::Camel);
    EXPECT_EQ(c.outputs[0].prefix, "/facebox");
    EXPECT_EQ(c.outputs[0].line, 1);
    EXPECT_EQ(c.outputs[1].subject, "");  // the box name
    EXPECT_FALSE(c.outputs[1].mirror);
    EXPECT_EQ(c.outputs[1].line, 4);
}

TEST(Config, RegionWithoutGroupsIsFineAndNamespacesAreSeparate) {
    // "lower" has markers but no group or blendshape; "jaw" is both a marker and a group.
    const Config c = parseConfig(withLayout(R"([[marker]]
name = "jaw"
color = "green"
at = [10, 10]
region = "lower"
[[marker]]
name = "g1"
color = "blue"
at = [20, 20]
region = "upper"
)"),
                                 "t.toml");
    EXPECT_EQ(c.layout.regions, (std::vector<std::string>{"lower", "upper"}));
    EXPECT_EQ(c.layout.markers.size(), 3U);
    EXPECT_EQ(c.layout.blendshapes[0].influence, (std::vector<float>{0.0F, 1.0F, 1.0F}));
}

struct ErrorCase {
    const char* what;
    std::string text;
    const char* expected;  // substring of the message
};

void expectErrors(const std::vector<ErrorCase>& cases) {
    for (const ErrorCase& c : cases) {
        SCOPED_TRACE(c.what);
        const std::string message = errorOf(c.text);
        EXPECT_NE(message.find(c.expected), std::string::npos)
            << "  message:  " << message << "\n  expected: " << c.expected;
    }
}

// [[eye]] (issue 13 item 1): a side each, anchors resolved to marker indices, offset and size.
TEST(Config, Eyes) {
    const Config c = parseConfig(withLayout(R"([[eye]]
side = "left"
anchors = ["m1", "m0"]
offset = [5, -3.5]
size = [80, 48]
[[eye]]
side = "right"
anchors = ["m0"]
[[marker]]
name = "m0"
color = "green"
at = [50.0, 50.0]
region = "upper"
)"),
                                 "t.toml");
    ASSERT_EQ(c.layout.eyes.size(), 2U);
    const EyeDef& l = c.layout.eyes[0];
    EXPECT_EQ(l.side, EyeSide::Left);
    // m1 is kMinimalLayout's, after this snippet in the file but first in the layout.
    EXPECT_EQ(l.anchors,
              (std::vector<int>{c.layout.markerIndex("m1"), c.layout.markerIndex("m0")}));
    EXPECT_FLOAT_EQ(l.offset.x, 5.0F);
    EXPECT_FLOAT_EQ(l.offset.y, -3.5F);
    EXPECT_EQ(l.window_w, 80);
    EXPECT_EQ(l.window_h, 48);
    const EyeDef& r = c.layout.eyes[1];
    EXPECT_EQ(r.side, EyeSide::Right);
    EXPECT_FLOAT_EQ(r.offset.x, 0.0F);  // defaults
    EXPECT_EQ(r.window_w, 96);
    EXPECT_EQ(r.window_h, 64);
    EXPECT_TRUE(parseConfig(withLayout(""), "t.toml").layout.eyes.empty());  // eyes are optional
    const std::string summary = configSummary(c);
    EXPECT_NE(summary.find("eyes: left (80x48 from m1 m0); right (96x64 from m0)"),
              std::string::npos)
        << summary;
}

TEST(ConfigErrors, Eyes) {
    const auto eye = [](const std::string& body) { return withLayout("[[eye]]\n" + body); };
    expectErrors({
        {"no side", eye("anchors = [\"m1\"]\n"), "t.toml:1: eye #1: missing key \"side\""},
        {"bad side", eye("side = \"up\"\nanchors = [\"m1\"]\n"),
         "t.toml:2: eye #1 side: expected "},
        {"side not a string", eye("side = 1\nanchors = [\"m1\"]\n"),
         "t.toml:2: eye #1 side: expected a string, got integer"},
        {"unknown key", eye("side = \"left\"\nanchors = [\"m1\"]\nwindow = [80, 40]\n"),
         "t.toml:4: eye \"left\": unknown key \"window\""},
        {"no anchors", eye("side = \"left\"\n"), "t.toml:1: eye \"left\": missing key \"anchors\""},
        {"empty anchors", eye("side = \"left\"\nanchors = []\n"),
         "t.toml:3: eye \"left\" anchors: expected a non-empty array of marker names, got an "
         "empty array"},
        {"anchors not an array", eye("side = \"left\"\nanchors = \"m1\"\n"),
         "t.toml:3: eye \"left\" anchors: expected a non-empty array of marker names, got string"},
        {"anchor not a name", eye("side = \"left\"\nanchors = [\"m1\", 2]\n"),
         "t.toml:3: eye \"left\" anchors: expected marker names, got integer as element 2"},
        {"unknown anchor", eye("side = \"left\"\nanchors = [\"m2\"]\n"),
         "t.toml:3: eye \"left\" anchors: unknown marker \"m2\" (did you mean \"m1\"?)"},
        {"anchor twice", eye("side = \"left\"\nanchors = [\"m1\", \"m1\"]\n"),
         "t.toml:3: eye \"left\" anchors: marker \"m1\" is listed twice"},
        {"size too small", eye("side = \"left\"\nanchors = [\"m1\"]\nsize = [8, 64]\n"),
         "t.toml:4: eye \"left\" size: must be between 16 and 1000 pixels each, got [8, 64]"},
        {"size not whole", eye("side = \"left\"\nanchors = [\"m1\"]\nsize = [80.5, 64]\n"),
         "t.toml:4: eye \"left\" size: expected [width, height] in whole pixels, got float"},
        {"size of three", eye("side = \"left\"\nanchors = [\"m1\"]\nsize = [80, 64, 1]\n"),
         "t.toml:4: eye \"left\" size: expected [width, height] in whole pixels, got an array of "
         "3"},
        {"offset off the frame", eye("side = \"left\"\nanchors = [\"m1\"]\noffset = [2000, 0]\n"),
         "t.toml:4: eye \"left\" offset: [2000, 0] is larger than the 1280x720 camera frame"},
        {"offset not numbers", eye("side = \"left\"\nanchors = [\"m1\"]\noffset = [\"a\", 0]\n"),
         "t.toml:4: eye \"left\" offset: expected [dx, dy] in pixels, got string as element 1"},
        {"two left eyes",
         eye("side = \"left\"\nanchors = [\"m1\"]\n[[eye]]\nside = \"left\"\nanchors = [\"m1\"]\n"),
         "t.toml:5: eye \"left\" side: a second left eye, the first is on line 2"},
        {"three eyes",
         eye("side = \"left\"\nanchors = [\"m1\"]\n[[eye]]\nside = \"right\"\nanchors = "
             "[\"m1\"]\n[[eye]]\nside = \"right\"\nanchors = [\"m1\"]\n"),
         "t.toml:7: too many [[eye]] entries (3): at most 2"},
        {"not an array of tables", withLayout("eye = 1\n"),
         "t.toml:1: eye: expected [[eye]] (an array of tables), got integer"},
    });
}

// [eyes]: the calibration marks' angles, the channels' full scale and the gaze's smoothing.
TEST(Config, EyeSettings) {
    const Config d = parseConfig(withLayout(""), "t.toml");
    EXPECT_EQ(d.pipeline.eyes.look_side_deg, 25.0F);
    EXPECT_TRUE(d.pipeline.eyes.smoothing);
    const Config c = parseConfig(withLayout("[eyes]\nlook_side_deg = 30\nlook_up_deg = 12\n"
                                            "look_down_deg = 18.5\nlook_full_deg = 35\n"
                                            "smoothing = \"none\"\nbeta = 0.5\n"),
                                 "t.toml");
    EXPECT_EQ(c.pipeline.eyes.look_side_deg, 30.0F);
    EXPECT_EQ(c.pipeline.eyes.look_up_deg, 12.0F);
    EXPECT_EQ(c.pipeline.eyes.look_down_deg, 18.5F);
    EXPECT_EQ(c.pipeline.eyes.look_full_deg, 35.0F);
    EXPECT_FALSE(c.pipeline.eyes.smoothing);
    EXPECT_EQ(c.pipeline.eyes.beta, 0.5);
    expectErrors({
        {"angle too large", withLayout("[eyes]\nlook_side_deg = 80\n"), "t.toml:2: [eyes] look_side_deg: must be at most 60, got 80"},
        {"unknown key", withLayout("[eyes]\nlook_left = 20\n"), "t.toml:2: [eyes]: unknown key \"look_left\""},
        {"bad smoothing", withLayout("[eyes]\nsmoothing = \"median\"\n"), "t.toml:2: [eyes] smoothing: expected \"none\" or \"one_euro\", got \"median\""},
        // An eye measures its own channels: a blendshape of that name would be sent twice.
        {"blendshape named like an eye channel",
         withLayout("[[eye]]\nside = \"left\"\nanchors = [\"m1\"]\n[[blendshape]]\n"
                    "name = \"eyeBlinkLeft\"\ngroup = \"g1\"\n"),
         "t.toml:4: blendshape \"eyeBlinkLeft\": the left [[eye]] measures this channel itself"},
    });
}

// [camera.lens] (issue 12 item 3): both models land in LensConfig, every mistake names its line.
TEST(Config, LensPinholeAndFisheye) {
    const Config none = parseConfig(withLayout("[camera]\nwidth = 640\nheight = 480\n"), "t.toml");
    EXPECT_FALSE(none.camera.lens.has_value());
    const Config c = parseConfig(withLayout(R"([camera]
width = 640
height = 480
[camera.lens]
fx = 500.5
fy = 501
cx = 319.5
cy = 239.5
k1 = -0.25
k2 = 0.08
p1 = 0.001
p2 = -0.001
)"),
                                 "t.toml");
    ASSERT_TRUE(c.camera.lens.has_value());
    const LensConfig& l = *c.camera.lens;
    EXPECT_EQ(l.model, LensConfig::Model::Pinhole);
    EXPECT_EQ(l.fx, 500.5);
    EXPECT_EQ(l.fy, 501.0);
    EXPECT_EQ(l.cx, 319.5);
    EXPECT_EQ(l.cy, 239.5);
    EXPECT_EQ(l.k1, -0.25);
    EXPECT_EQ(l.k2, 0.08);
    EXPECT_EQ(l.p1, 0.001);
    EXPECT_EQ(l.p2, -0.001);
    EXPECT_EQ(l.k3, 0.0);  // absent: 0
    const std::string summary = configSummary(c);
    EXPECT_NE(summary.find("lens: pinhole, fx 500.5, fy 501, centre 319.5, 239.5, k1 -0.25"),
              std::string::npos)
        << summary;
    const Config f = parseConfig(withLayout("[camera.lens]\nmodel = \"fisheye\"\nfx = 600\n"
                                            "fy = 600\ncx = 640\ncy = 360\nk1 = 0.05\nk4 = -0.01\n"),
                                 "t.toml");
    ASSERT_TRUE(f.camera.lens.has_value());
    EXPECT_EQ(f.camera.lens->model, LensConfig::Model::Fisheye);
    EXPECT_EQ(f.camera.lens->k1, 0.05);
    EXPECT_EQ(f.camera.lens->k4, -0.01);
}

TEST(ConfigErrors, Lens) {
    const std::string head = "[camera]\nwidth = 640\nheight = 480\n[camera.lens]\n";
    const std::string ok = "fx = 500\nfy = 500\ncx = 320\ncy = 240\n";
    expectErrors({
        {"unknown key", withLayout(head + ok + "k5 = 0.1\n"),
         "t.toml:9: [camera.lens]: unknown key \"k5\""},
        {"not a table", withLayout("[camera]\nlens = 3\n"),
         "t.toml:2: [camera] lens: expected a table ([camera.lens]), got integer"},
        {"model", withLayout(head + "model = \"fish\"\n" + ok),
         "t.toml:5: [camera.lens] model: "},
        {"missing fx", withLayout(head + "fy = 500\ncx = 320\ncy = 240\n"),
         "t.toml:4: [camera.lens]: missing key \"fx\""},
        {"fx zero", withLayout(head + "fx = 0\nfy = 500\ncx = 320\ncy = 240\n"),
         "t.toml:5: [camera.lens] fx: must be greater than 0, got 0"},
        {"fy negative", withLayout(head + "fx = 500\nfy = -2\ncx = 320\ncy = 240\n"),
         "t.toml:6: [camera.lens] fy: must be greater than 0, got -2"},
        {"not finite", withLayout(head + ok + "k1 = nan\n"),
         "t.toml:9: [camera.lens] k1: expected a finite number"},
        {"infinite", withLayout(head + "fx = inf\nfy = 500\ncx = 320\ncy = 240\n"),
         "t.toml:5: [camera.lens] fx: expected a finite number"},
        {"not a number", withLayout(head + ok + "k2 = \"0.1\"\n"),
         "t.toml:9: [camera.lens] k2: expected a number, got string"},
        {"centre outside the frame", withLayout(head + "fx = 500\nfy = 500\ncx = 959.5\ncy = 240\n"),
         "t.toml:7: [camera.lens] cx: must be at most 639, got 959.5"},
        {"fisheye has no p1", withLayout(head + "model = \"fisheye\"\n" + ok + "p1 = 0.01\n"),
         "t.toml:10: [camera.lens] p1: the fisheye model has no tangential distortion"},
        {"pinhole has no k4", withLayout(head + ok + "k4 = 0.01\n"),
         "t.toml:9: [camera.lens] k4: the pinhole model takes k1, k2, p1, p2, k3"},
    });
}

TEST(ConfigErrors, TomlSyntaxErrorHasFileAndLine) {
    const std::string message = errorOf("[camera]\nwidth = 640\nheight =\n");
    EXPECT_EQ(message.rfind("t.toml:3: ", 0), 0U) << message;
}

TEST(ConfigErrors, UnknownKeysInEveryTable) {
    expectErrors({
        {"top level", withLayout("camra = 1\n"),
         "t.toml:1: unknown key \"camra\" (did you mean \"camera\"?)"},
        {"camera", withLayout("[camera]\nwidth = 640\nwidht = 640\n"),
         "t.toml:3: [camera]: unknown key \"widht\" (did you mean \"width\"?)"},
        {"tracking", withLayout("[tracking]\nthreshold = 0.1\n"),
         "t.toml:2: [tracking]: unknown key \"threshold\""},
        {"smoothing", withLayout("[smoothing]\nsample = 4\n"),
         "t.toml:2: [smoothing]: unknown key \"sample\" (did you mean \"samples\"?)"},
        {"solver", withLayout("[solver]\nlambda = 1\n"),
         "t.toml:2: [solver]: unknown key \"lambda\""},
        {"calibration", withLayout("[calibration]\n\nframes = 3\n"),
         "t.toml:3: [calibration]: unknown key \"frames\""},
        {"http", withLayout("[http]\nport = 80\n"), "t.toml:2: [http]: unknown key \"port\""},
        {"gpio", withLayout("[gpio]\nled = 3\n"), "t.toml:2: [gpio]: unknown key \"led\""},
        {"recording", withLayout("[recording]\ndirectory = \"/x\"\n"),
         "t.toml:2: [recording]: unknown key \"directory\""},
        {"output", withLayout("[[output]]\ntype = \"vmc\"\ntarget = \"h:1\"\nport = 1\n"),
         "t.toml:4: output #1: unknown key \"port\""},
        {"marker", R"([[marker]]
name = "brow_l_1"
colour = "blue"
at = [1, 1]
region = "upper"
)",
         "t.toml:3: marker \"brow_l_1\": unknown key \"colour\" (did you mean \"color\"?)"},
        {"group", withLayout("[[group]]\nname = \"g2\"\nregion = \"upper\"\nblendshapes = []\n"),
         "t.toml:4: group \"g2\": unknown key \"blendshapes\""},
        {"blendshape", withLayout("[[blendshape]]\nname = \"b2\"\ngroup = \"g1\"\nweight = 1\n"),
         "t.toml:4: blendshape \"b2\": unknown key \"weight\""},
    });
}

TEST(ConfigErrors, WrongValueTypes) {
    expectErrors({
        {"number", withLayout("[tracking]\nthreshold_low = \"0.1\"\n"),
         "t.toml:2: [tracking] threshold_low: expected a number, got string"},
        {"integer", withLayout("[camera]\nwidth = 640.0\n"),
         "t.toml:2: [camera] width: expected an integer, got float"},
        {"string", withLayout("[camera]\nsource = 0\n"),
         "t.toml:2: [camera] source: expected a string, got integer"},
        {"boolean", withLayout("[gpio]\nactive_low = 1\n"),
         "t.toml:2: [gpio] active_low: expected a boolean (true or false), got integer"},
        {"control", withLayout("[camera.controls]\nbrightness = 10\nfocus_auto = \"off\"\n"),
         "t.toml:3: [camera.controls] focus_auto: expected an integer or boolean, got string"},
        {"section", withLayout("tracking = 1\n"),
         "t.toml:1: tracking: expected a table ([tracking]), got integer"},
        {"array of tables", "[marker]\nname = \"m\"\n",
         "t.toml:1: marker: expected [[marker]] (an array of tables), got table"},
        {"influence",
         withLayout("[[blendshape]]\nname = \"b2\"\ngroup = \"g1\"\ninfluence = [1.0]\n"),
         "t.toml:4: blendshape \"b2\" influence: expected a table of marker = weight, got array"},
        {"influence value",
         withLayout("[[blendshape]]\nname = \"b2\"\ngroup = \"g1\"\ninfluence = { m1 = \"1\" }\n"),
         "t.toml:4: blendshape \"b2\" influence: m1: expected a number, got string"},
    });
}

// Two markers and a group: line 1 [[marker]] m1 (lines 1-5), [[marker]] (lines 7-11), ...
std::string twoMarkers(const std::string& second) {
    return "[[marker]]\nname = \"m1\"\ncolor = \"blue\"\nat = [10, 10]\nregion = \"upper\"\n\n" +
           second +
           "\n[[group]]\nname = \"g1\"\nregion = \"upper\"\n"
           "[[blendshape]]\nname = \"b1\"\ngroup = \"g1\"\n";
}

TEST(ConfigErrors, Markers) {
    expectErrors({
        {"duplicate",
         twoMarkers(
             "[[marker]]\nname = \"m1\"\ncolor = \"blue\"\nat = [20, 20]\nregion = \"upper\""),
         "t.toml:8: marker \"m1\": duplicate name, first defined on line 2"},
        {"no region", twoMarkers("[[marker]]\nname = \"m2\"\ncolor = \"blue\"\nat = [20, 20]"),
         "t.toml:7: marker \"m2\": missing key \"region\""},
        {"no name", twoMarkers("[[marker]]\ncolor = \"blue\"\nat = [20, 20]\nregion = \"upper\""),
         "t.toml:7: marker #2: missing key \"name\""},
        {"bad name",
         twoMarkers(
             "[[marker]]\nname = \"m 2\"\ncolor = \"blue\"\nat = [20, 20]\nregion = \"upper\""),
         "t.toml:8: marker #2 name: \"m 2\" may contain only letters, digits"},
        {"no color", twoMarkers("[[marker]]\nname = \"m2\"\nat = [20, 20]\nregion = \"upper\""),
         "t.toml:7: marker \"m2\": missing key \"color\""},
        {"bad color",
         twoMarkers(
             "[[marker]]\nname = \"m2\"\ncolor = \"red\"\nat = [20, 20]\nregion = \"upper\""),
         "t.toml:9: marker \"m2\" color: expected \"blue\" or \"green\", got \"red\""},
        {"no at", twoMarkers("[[marker]]\nname = \"m2\"\ncolor = \"blue\"\nregion = \"upper\""),
         "t.toml:7: marker \"m2\": missing key \"at\""},
        {"at one number",
         twoMarkers("[[marker]]\nname = \"m2\"\ncolor = \"blue\"\nat = [20]\nregion = \"upper\""),
         "t.toml:10: marker \"m2\" at: expected [x, y] in pixels, got an array of 1"},
        {"at string",
         twoMarkers(
             "[[marker]]\nname = \"m2\"\ncolor = \"blue\"\nat = [20, \"y\"]\nregion = \"upper\""),
         "t.toml:10: marker \"m2\" at: expected [x, y] in pixels, got string as element 2"},
        {"at not array",
         twoMarkers("[[marker]]\nname = \"m2\"\ncolor = \"blue\"\nat = 20\nregion = \"upper\""),
         "t.toml:10: marker \"m2\" at: expected [x, y] in pixels, got integer"},
        {"at outside frame",
         twoMarkers(
             "[[marker]]\nname = \"m2\"\ncolor = \"blue\"\nat = [1300, 20]\nregion = \"upper\""),
         "t.toml:10: marker \"m2\" at: [1300, 20] is outside the 1280x720 camera frame"},
        {"window zero",
         twoMarkers("[[marker]]\nname = \"m2\"\ncolor = \"blue\"\nat = [20, 20]\nwindow = [0, "
                    "28]\nregion = \"upper\""),
         "t.toml:11: marker \"m2\" window: must be between 1 and 1000 pixels each, got [0, 28]"},
        {"window negative",
         twoMarkers("[[marker]]\nname = \"m2\"\ncolor = \"blue\"\nat = [20, 20]\nwindow = [28, "
                    "-4]\nregion = \"upper\""),
         "t.toml:11: marker \"m2\" window: must be between 1 and 1000 pixels each, got [28, -4]"},
        {"window too large",
         twoMarkers("[[marker]]\nname = \"m2\"\ncolor = \"blue\"\nat = [20, 20]\nwindow = [2000, "
                    "28]\nregion = \"upper\""),
         "t.toml:11: marker \"m2\" window: must be between 1 and 1000 pixels each, got [2000, 28]"},
        {"window float",
         twoMarkers("[[marker]]\nname = \"m2\"\ncolor = \"blue\"\nat = [20, 20]\nwindow = [28.5, "
                    "28]\nregion = \"upper\""),
         "t.toml:11: marker \"m2\" window: expected [width, height] in whole pixels, got float as "
         "element 1"},
        {"window three",
         twoMarkers("[[marker]]\nname = \"m2\"\ncolor = \"blue\"\nat = [20, 20]\nwindow = [28, 28, "
                    "28]\nregion = \"upper\""),
         "t.toml:11: marker \"m2\" window: expected [width, height] in whole pixels, got an array "
         "of 3"},
        {"window scalar",
         twoMarkers("[[marker]]\nname = \"m2\"\ncolor = \"blue\"\nat = [20, 20]\nwindow = "
                    "28\nregion = \"upper\""),
         "t.toml:11: marker \"m2\" window: expected [width, height] in whole pixels, got integer"},
        {"none", "[camera]\nwidth = 640\n", "t.toml:1: no [[marker]] defined"},
    });
}

TEST(ConfigErrors, GroupsAndBlendshapes) {
    const std::string markers =
        "[[marker]]\nname = \"m1\"\ncolor = \"blue\"\nat = [10, 10]\nregion = \"upper\"\n"
        "[[marker]]\nname = \"m2\"\ncolor = \"green\"\nat = [10, 90]\nregion = \"lower\"\n";  // lines
                                                                                              // 1-10
    expectErrors({
        {"duplicate group",
         markers + "[[group]]\nname = \"g1\"\nregion = \"upper\"\n[[group]]\nname = \"g1\"\nregion "
                   "= \"lower\"\n",
         "t.toml:15: group \"g1\": duplicate name, first defined on line 12"},
        {"group region without markers", markers + "[[group]]\nname = \"g1\"\nregion = \"uper\"\n",
         "t.toml:13: group \"g1\" region: no marker has region \"uper\" (did you mean \"upper\"?)"},
        {"group without region", markers + "[[group]]\nname = \"g1\"\n",
         "t.toml:11: group \"g1\": missing key \"region\""},
        {"group without blendshape",
         markers + "[[group]]\nname = \"g1\"\nregion = \"upper\"\n[[group]]\nname = \"g2\"\nregion "
                   "= \"lower\"\n"
                   "[[blendshape]]\nname = \"b1\"\ngroup = \"g1\"\n",
         "t.toml:14: group \"g2\": has no blendshape"},
        {"duplicate blendshape",
         markers + "[[group]]\nname = \"g1\"\nregion = \"upper\"\n[[blendshape]]\nname = "
                   "\"b1\"\ngroup = \"g1\"\n"
                   "[[blendshape]]\nname = \"b1\"\ngroup = \"g1\"\n",
         "t.toml:18: blendshape \"b1\": duplicate name, first defined on line 15"},
        {"missing group",
         markers + "[[group]]\nname = \"g1\"\nregion = \"upper\"\n[[blendshape]]\nname = "
                   "\"b1\"\ngroup = \"g2\"\n",
         "t.toml:16: blendshape \"b1\" group: unknown group \"g2\" (did you mean \"g1\"?)"},
        {"blendshape without group",
         markers + "[[group]]\nname = \"g1\"\nregion = \"upper\"\n[[blendshape]]\nname = \"b1\"\n",
         "t.toml:14: blendshape \"b1\": missing key \"group\""},
        {"influence unknown marker",
         markers + "[[group]]\nname = \"g1\"\nregion = \"upper\"\n[[blendshape]]\nname = "
                   "\"b1\"\ngroup = \"g1\"\n"
                   "[blendshape.influence]\nm1 = 1.0\nm9 = 0.5\n",
         "t.toml:19: blendshape \"b1\" influence: unknown marker \"m9\""},
        {"influence outside region",
         markers + "[[group]]\nname = \"g1\"\nregion = \"upper\"\n[[blendshape]]\nname = "
                   "\"b1\"\ngroup = \"g1\"\n"
                   "influence = { m1 = 1.0, m2 = 1.0 }\n",
         "t.toml:17: blendshape \"b1\" influence: marker \"m2\" is in region \"lower\", not in "
         "region \"upper\" of group \"g1\""},
        {"influence out of range",
         markers + "[[group]]\nname = \"g1\"\nregion = \"upper\"\n[[blendshape]]\nname = "
                   "\"b1\"\ngroup = \"g1\"\n"
                   "influence = { m1 = 50 }\n",
         "t.toml:17: blendshape \"b1\" influence: m1: must be between -10 and 10, got 50"},
        {"influence all zero",
         markers + "[[group]]\nname = \"g1\"\nregion = \"upper\"\n[[blendshape]]\nname = "
                   "\"b1\"\ngroup = \"g1\"\n"
                   "influence = { m1 = 0.0 }\n",
         "t.toml:17: blendshape \"b1\" influence: is 0 for every marker"},
    });
}

TEST(ConfigErrors, ValuesAndRanges) {
    expectErrors({
        {"thresholds crossed",
         withLayout("[tracking]\nthreshold_low = 0.5\nthreshold_high = 0.3\n"),
         "t.toml:3: [tracking] threshold_high: threshold_low (0.5) must be below threshold_high "
         "(0.3)"},
        {"thresholds equal via default", withLayout("[tracking]\nthreshold_low = 0.5\n"),
         "t.toml:2: [tracking] threshold_low: threshold_low (0.5) must be below threshold_high "
         "(0.5)"},
        {"threshold too high", withLayout("[tracking]\nthreshold_high = 3\n"),
         "t.toml:2: [tracking] threshold_high: must be at most 2, got 3"},
        {"threshold too low", withLayout("[tracking]\nthreshold_low = -2.5\n"),
         "t.toml:2: [tracking] threshold_low: must be at least -2, got -2.5"},
        {"prediction", withLayout("[tracking]\nprediction = \"accel\"\n"),
         "t.toml:2: [tracking] prediction: expected \"none\", \"velocity\" or \"acceleration\", "
         "got \"accel\""},
        {"key", withLayout("[tracking]\nkey = \"luma\"\n"),
         "t.toml:2: [tracking] key: expected \"chroma\" or \"window-luma\", got \"luma\""},
        {"key reference luma", withLayout("[tracking]\nkey_reference_luma = 0\n"),
         "t.toml:2: [tracking] key_reference_luma: must be at least 0.05, got 0"},
        {"filter", withLayout("[smoothing]\nfilter = \"kalman\"\n"),
         "t.toml:2: [smoothing] filter: expected \"none\", \"moving_average\" or \"one_euro\", got "
         "\"kalman\""},
        {"samples", withLayout("[smoothing]\nsamples = 0\n"),
         "t.toml:2: [smoothing] samples: must be between 1 and 240, got 0"},
        {"fps zero", withLayout("[camera]\nfps = 0\n"),
         "t.toml:2: [camera] fps: must be greater than 0, got 0"},
        {"fps negative", withLayout("[camera]\nfps = -30\n"),
         "t.toml:2: [camera] fps: must be greater than 0, got -30"},
        {"width zero", withLayout("[camera]\nwidth = 0\n"),
         "t.toml:2: [camera] width: must be between 1 and 8192, got 0"},
        {"height negative", withLayout("[camera]\nheight = -720\n"),
         "t.toml:2: [camera] height: must be between 1 and 8192, got -720"},
        {"odd width", withLayout("[camera]\nwidth = 641\n"),
         "t.toml:2: [camera] width: must be even"},
        {"pixel format", withLayout("[camera]\npixel_format = \"H264\"\n"),
         "t.toml:2: [camera] pixel_format: expected \"YUYV\" or \"MJPG\", got \"H264\""},
        {"empty source", withLayout("[camera]\nsource = \"\"\n"),
         "t.toml:2: [camera] source: must not be empty"},
        {"capture_frames", withLayout("[calibration]\ncapture_frames = 0\n"),
         "t.toml:2: [calibration] capture_frames: must be between 1 and 10000, got 0"},
        {"iterations", withLayout("[tracking]\niterations = 0\n"),
         "t.toml:2: [tracking] iterations: must be between 1 and 10, got 0"},
        {"regularization", withLayout("[solver]\nregularization = -1\n"),
         "t.toml:2: [solver] regularization: must be at least 0, got -1"},
        {"nan", withLayout("[smoothing]\nbeta = nan\n"),
         "t.toml:2: [smoothing] beta: expected a finite number"},
        {"listen", withLayout("[http]\nlisten = \"8080\"\n"),
         "t.toml:2: [http] listen: expected host:port"},
        {"token", withLayout("[http]\ntoken = \"a b\"\n"),
         "t.toml:2: [http] token: must not contain spaces"},
        {"gpio line twice", withLayout("[gpio]\nrest_line = 5\npose_line = 5\n"),
         "t.toml:3: [gpio] pose_line: pose_line and rest_line are both line 5"},
        {"gpio line range", withLayout("[gpio]\nled_line = -1\n"),
         "t.toml:2: [gpio] led_line: must be between 0 and 1023, got -1"},
        {"empty dir", withLayout("[recording]\ndir = \"\"\n"),
         "t.toml:2: [recording] dir: must not be empty"},
    });
}

TEST(ConfigErrors, Outputs) {
    expectErrors({
        {"type", withLayout("[[output]]\ntype = \"udp\"\ntarget = \"h:1\"\n"),
         "t.toml:2: output #1 type: expected \"vmc\", \"osc\" or \"livelink\", got \"udp\""},
        {"no type", withLayout("[[output]]\ntarget = \"h:1\"\n"),
         "t.toml:1: output #1: missing key \"type\""},
        {"no target", withLayout("[[output]]\ntype = \"vmc\"\n"),
         "t.toml:1: output #1: missing key \"target\""},
        {"target without port",
         withLayout("[[output]]\ntype = \"vmc\"\ntarget = \"192.168.1.20\"\n"),
         "t.toml:3: output #1 target: expected host:port (e.g. \"192.168.1.20:39539\"), got "
         "\"192.168.1.20\""},
        {"target bad port", withLayout("[[output]]\ntype = \"vmc\"\ntarget = \"host:70000\"\n"),
         "t.toml:3: output #1 target: expected host:port"},
        {"names", withLayout("[[output]]\ntype = \"vmc\"\ntarget = \"h:1\"\nnames = \"snake\"\n"),
         "t.toml:4: output #1 names: expected \"camel\", \"pascal\" or \"underscore\", got "
         "\"snake\""},
        {"prefix on vmc",
         withLayout("[[output]]\ntype = \"vmc\"\ntarget = \"h:1\"\nprefix = \"/x\"\n"),
         "t.toml:4: output #1 prefix: only applies to type \"osc\""},
        {"bad prefix",
         withLayout("[[output]]\ntype = \"osc\"\ntarget = \"h:1\"\nprefix = \"face\"\n"),
         "t.toml:4: output #1 prefix: expected an OSC address"},
        {"mirror on osc",
         withLayout("[[output]]\ntype = \"osc\"\ntarget = \"h:1\"\nmirror = true\n"),
         "t.toml:4: output #1 mirror: only applies to type \"livelink\""},
        {"names on livelink",
         withLayout("[[output]]\ntype = \"livelink\"\ntarget = \"h:1\"\nnames = \"camel\"\n"),
         "t.toml:4: output #1 names: does not apply to type \"livelink\""},
        {"duplicate",
         withLayout("[[output]]\ntype = \"vmc\"\ntarget = \"h:1\"\n[[output]]\ntype = "
                    "\"vmc\"\ntarget = \"h:1\"\n"),
         "t.toml:4: output #2: same type and target as output #1 (line 1)"},
    });
}

// Names with control characters are refused and echoed escaped: the message stays one line.
TEST(ConfigErrors, ControlCharactersInNamesAreEscaped) {
    const std::vector<std::pair<std::string, std::string>> cases = {
        {twoMarkers("[[marker]]\nname = \"m\\nx\"\ncolor = \"blue\"\nat = [20, 20]\n"
                    "region = \"upper\""),
         "t.toml:8: marker #2 name: \"m\\nx\" may contain only letters, digits"},
        {twoMarkers("[[marker]]\nname = \"m2\"\ncolor = \"blue\"\nat = [20, 20]\n"
                    "region = \"up\\u001b[2Jper\""),
         "t.toml:11: marker \"m2\" region: \"up\\x1b[2Jper\" may contain only"},
        {"[camera]\nsource = \"v4l2:\"\n" + std::string(kMinimalLayout),
         "t.toml:2: [camera] source: bad source 'v4l2:'"},
        {"[camera]\nsource = \"a\\nb\"\n" + std::string(kMinimalLayout),
         "t.toml:2: [camera] source: bad source \"a\\nb\": contains a control character"},
    };
    for (const auto& [text, expected] : cases) {
        const std::string message = errorOf(text);
        EXPECT_EQ(message.find('\n'), std::string::npos) << message;
        EXPECT_NE(message.find(expected), std::string::npos)
            << "  message:  " << message << "\n  expected: " << expected;
    }
}

// A layout much larger than a face is refused at once, and names are short: these used to
// take 30-50 s (quadratic lookups) before being accepted or refused.
TEST(ConfigErrors, LayoutLimitsAreCheckedEarly) {
    const auto markers = [](int n, const std::string& region_prefix, int regions) {
        std::string t;
        for (int i = 0; i < n; ++i) {
            t += "[[marker]]\nname = \"m" + std::to_string(i) +
                 "\"\ncolor = \"blue\"\nat = [10, 10]\nregion = \"" + region_prefix +
                 std::to_string(i % regions) + "\"\n";
        }
        return t;
    };
    const auto start = std::chrono::steady_clock::now();
    EXPECT_NE(errorOf(markers(1025, "r", 1)).find("too many [[marker]] entries (1025): at most 1024"),
              std::string::npos)
        << errorOf(markers(1025, "r", 1));
    EXPECT_NE(errorOf(markers(65, "r", 65)).find("too many regions: at most 64"), std::string::npos)
        << errorOf(markers(65, "r", 65));
    EXPECT_NE(errorOf(twoMarkers("[[marker]]\nname = \"" + std::string(65, 'n') +
                                 "\"\ncolor = \"blue\"\nat = [20, 20]\nregion = \"upper\""))
                  .find("is longer than 64 bytes"),
              std::string::npos);
    // 1024 markers in one region and a blendshape whose influence names every one: accepted,
    // quickly (hash lookups).
    std::string big = markers(1024, "r", 1) + "[[group]]\nname = \"g\"\nregion = \"r0\"\n" +
                      "[[blendshape]]\nname = \"b\"\ngroup = \"g\"\ninfluence = { ";
    for (int i = 0; i < 1024; ++i) big += (i > 0 ? ", m" : "m") + std::to_string(i) + " = 1.0";
    big += " }\n";
    EXPECT_EQ(errorOf("[camera]\nwidth = 1280\n" + big), "(no error)");
    EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(5));
}

// Numbers from the file are range-checked with the file's line: a huge integer is an error,
// not a wrapped int.
TEST(ConfigErrors, HugeNumbersAreRangeErrors) {
    expectErrors({
        {"huge width", withLayout("[camera]\nwidth = 9223372036854775807\n"),
         "t.toml:2: [camera] width: must be between 1 and 8192"},
        {"huge at", twoMarkers("[[marker]]\nname = \"m2\"\ncolor = \"blue\"\n"
                               "at = [2147483647, 20]\nregion = \"upper\""),
         "t.toml:10: marker \"m2\" at: [2.14748e+09, 20] is outside the 1280x720 camera frame"},
        {"huge float", twoMarkers("[[marker]]\nname = \"m2\"\ncolor = \"blue\"\n"
                                  "at = [1e300, 20]\nregion = \"upper\""),
         "is outside the 1280x720 camera frame"},
    });
}

TEST(ConfigErrors, MessageUsesThePathAsGiven) {
    const fs::path dir =
        fs::temp_directory_path() / ("facebox_cfg_" + std::to_string(::getpid())) / "sub";
    fs::create_directories(dir);
    const std::string path = (dir / "bad.toml").string();
    std::ofstream(path) << "[camera]\nwidth = \"wide\"\n";
    try {
        loadConfig(path);
        FAIL() << "no error";
    } catch (const ConfigError& e) {
        EXPECT_EQ(std::string(e.what()),
                  path + ":2: [camera] width: expected an integer, got string");
    }
    fs::remove_all(dir.parent_path());
}

TEST(ConfigErrors, MissingFile) {
    try {
        loadConfig("/nonexistent/facebox.toml");
        FAIL() << "no error";
    } catch (const ConfigError& e) {
        EXPECT_NE(std::string(e.what()).find("/nonexistent/facebox.toml: cannot read"),
                  std::string::npos)
            << e.what();
    }
}

TEST(Config, LoadConfigSetsPath) {
    const fs::path path =
        fs::temp_directory_path() / ("facebox_ok_" + std::to_string(::getpid()) + ".toml");
    std::ofstream(path) << kFullConfig;
    const Config c = loadConfig(path.string());
    EXPECT_EQ(c.path, path.string());
    EXPECT_EQ(c.layout.markers.size(), 3U);
    fs::remove(path);
}

TEST(Config, SummaryNamesRegionsGroupsAndOutputs) {
    const std::string s = configSummary(parseConfig(kFullConfig, "full.toml"));
    EXPECT_NE(s.find("full.toml: ok"), std::string::npos) << s;
    EXPECT_NE(s.find("camera: v4l2:/dev/video2, 640x480 @ 60 fps, MJPG, 3 controls"),
              std::string::npos)
        << s;
    EXPECT_NE(s.find("layout: 3 markers in 2 regions, 2 groups, 3 blendshapes"), std::string::npos)
        << s;
    EXPECT_NE(s.find("region upper: 2 markers (0 blue, 2 green), 1 group, 2 blendshapes"),
              std::string::npos)
        << s;
    EXPECT_NE(s.find("  markers: brow_l_1 brow_r_1"), std::string::npos) << s;
    EXPECT_NE(s.find("  group brows_up: browInnerUp browOuterUpLeft"), std::string::npos) << s;
    EXPECT_NE(s.find("region lower: 1 marker (1 blue, 0 green), 1 group, 1 blendshape"),
              std::string::npos)
        << s;
    EXPECT_NE(s.find("vmc 192.168.1.20:39539 (pascal);"), std::string::npos) << s;
    EXPECT_NE(s.find("livelink 10.0.0.5:11111 (subject Actor1, mirrored)"), std::string::npos) << s;
    EXPECT_NE(s.find("gpio: gpiochip4"), std::string::npos) << s;
}

TEST(Config, ShippedDefaultConfigParses) {
    const std::string path = FACEBOX_SOURCE_DIR "/config/facebox.toml";
    if (!fs::exists(path)) GTEST_SKIP() << path << " not written yet";
    const Config c = loadConfig(path);
    EXPECT_GE(c.layout.markers.size(), 30U);  // SPEC: about 40 markers
    EXPECT_FALSE(c.layout.groups.empty());
    EXPECT_FALSE(c.layout.blendshapes.empty());
    for (const BlendshapeDef& b : c.layout.blendshapes) {
        EXPECT_EQ(b.influence.size(), c.layout.markers.size()) << b.name;
    }
    // Both eyes (where the synth draws them: test_pipeline_eyes.cpp checks the windows).
    ASSERT_EQ(c.layout.eyes.size(), 2U);
    EXPECT_EQ(c.layout.eyes[0].side, EyeSide::Left);
    EXPECT_EQ(c.layout.eyes[1].side, EyeSide::Right);
}

}  // namespace
}  // namespace facebox

namespace facebox {
namespace {

// [box], [timecode], [remote] and the stage keys of [recording] (issue 14).
TEST(Config, StageSections) {
    const Config d = parseConfig(withLayout(""), "t.toml");
    EXPECT_EQ(d.box.name, "");
    EXPECT_TRUE(d.box.advertise);
    EXPECT_EQ(d.timecode.rate, 30);
    EXPECT_EQ(d.timecode.source, TimecodeSource::Clock);
    EXPECT_TRUE(d.remote.enabled);
    EXPECT_EQ(d.remote.listen, "0.0.0.0:8000");
    EXPECT_TRUE(d.remote.allow.empty());
    EXPECT_TRUE(d.recording.livelink_csv);
    EXPECT_FALSE(d.recording.video);
    const Config c = parseConfig(withLayout(R"([box]
name = "actor-a"
advertise = false
[timecode]
rate = 25
source = "ltc"
ltc_device = "hw:1"
[remote]
listen = "127.0.0.1:9000"
allow = ["192.168.1.0/24", "10.0.0.7"]
[recording]
slate = "scene 4"
video = true
video_width = 320
)"),
                                 "t.toml");
    EXPECT_EQ(c.box.name, "actor-a");
    EXPECT_FALSE(c.box.advertise);
    EXPECT_EQ(c.timecode.rate, 25);
    EXPECT_EQ(c.timecode.source, TimecodeSource::Ltc);
    EXPECT_EQ(c.timecode.ltc_device, "hw:1");
    EXPECT_EQ(c.remote.listen, "127.0.0.1:9000");
    ASSERT_EQ(c.remote.allow.size(), 2U);
    EXPECT_TRUE(c.remote.allow[0].contains(0xC0A80142));   // 192.168.1.66
    EXPECT_FALSE(c.remote.allow[0].contains(0xC0A80242));  // 192.168.2.66
    EXPECT_TRUE(c.remote.allow[1].contains(0x0A000007));
    EXPECT_FALSE(c.remote.allow[1].contains(0x0A000008));
    EXPECT_EQ(c.recording.slate, "scene 4");
    EXPECT_TRUE(c.recording.video);
    EXPECT_EQ(c.recording.video_width, 320);
}

TEST(ConfigErrors, StageSections) {
    expectErrors({
        {"rate", withLayout("[timecode]\nrate = 29\n"),
         "t.toml:2: [timecode] rate: expected 24, 25, 30, 50 or 60, got 29"},
        {"source", withLayout("[timecode]\nsource = \"gps\"\n"), "t.toml:2: [timecode] source"},
        {"allow not a network", withLayout("[remote]\nallow = [\"192.168.1/24\"]\n"),
         "t.toml:2: [remote] allow: expected an IPv4 network such as \"192.168.1.0/24\", got "
         "\"192.168.1/24\""},
        {"allow prefix", withLayout("[remote]\nallow = [\"10.0.0.0/33\"]\n"), "t.toml:2: [remote] allow"},
        {"allow not an array", withLayout("[remote]\nallow = \"10.0.0.0/8\"\n"),
         "t.toml:2: [remote] allow: expected an array"},
        {"remote listen", withLayout("[remote]\nlisten = \"nowhere\"\n"),
         "t.toml:2: [remote] listen: expected host:port"},
        {"box name slash", withLayout("[box]\nname = \"a/b\"\n"), "t.toml:2: [box] name: expected"},
        {"slate", withLayout("[recording]\nslate = \"\"\n"), "t.toml:2: [recording] slate"},
        {"odd video width", withLayout("[recording]\nvideo_width = 321\n"),
         "t.toml:2: [recording] video_width: must be even"},
        {"unknown key", withLayout("[box]\nnmae = \"x\"\n"), "t.toml:2: [box]: unknown key \"nmae\""},
    });
}

}  // namespace
}  // namespace facebox
