// The HTTP API's pure parts (firmware-app/net/api_json.hpp, network.hpp helpers).
#include "firmware-app/net/api_json.hpp"

#include <gtest/gtest.h>

#include "firmware-app/config/default_config.hpp"
#include "firmware-app/config/host_port.hpp"
#include "firmware-app/net/network.hpp"
#include "firmware-app/net/router.hpp"
#include "hal/ltc_input.hpp"
#include "pipeline/error.hpp"

namespace facebox::net {
namespace {

TEST(ApiJson, FrameMessageKeepsConfigOrderAndCarriesEverything) {
    const Config config = defaultConfig();
    FrameResult r = makeFrameResult(config.layout);
    r.frame = 42;
    r.timestamp_ns = 1'500'000'000;
    r.weights[0] = 0.25F;
    r.markers[1].lost = true;
    r.timecode = timecodeOfDay(nsOfDay(Timecode{14, 5, 9, 21, 0.5F, 30}), 30);
    const auto j = nlohmann::ordered_json::parse(frameMessage(r, config.layout));
    EXPECT_EQ(j["type"], "frame");
    EXPECT_EQ(j["frame"], 42);
    EXPECT_EQ(j["timestamp_ns"], 1'500'000'000);
    EXPECT_EQ(j["timecode"], "14:05:09:21");
    EXPECT_NEAR(j["subframe"].get<double>(), 0.5, 1e-4);
    // The blendshapes in config order, then each eye's seven channels.
    const std::vector<std::string> names = outputChannelNames(config.layout);
    ASSERT_EQ(j["weights"].size(), names.size());
    std::size_t i = 0;
    for (const auto& [name, value] : j["weights"].items()) {
        EXPECT_EQ(name, names[i]) << "config order";
        ++i;
    }
    EXPECT_EQ(names[config.layout.blendshapes.size()], "eyeBlinkLeft");
    ASSERT_EQ(j["eye_angles"].size(), 4U);
    EXPECT_TRUE(j["eye_angles"].contains("leftEyeYaw"));
    EXPECT_TRUE(j["eye_angles"].contains("rightEyePitch"));
    EXPECT_FLOAT_EQ(j["weights"][config.layout.blendshapes[0].name].get<float>(), 0.25F);
    ASSERT_EQ(j["markers"].size(), config.layout.markers.size());
    EXPECT_TRUE(j["markers"][1]["lost"].get<bool>());
    EXPECT_EQ(j["residuals"].size(), config.layout.regions.size());
}

// The status's timecode (issue 14) from a real TimecodeClock on injected clocks: rate, source,
// the current timecode, adjtimex's figures, a warning when unsynchronised; with LTC configured
// (an LtcInput on a device that is not there) "ltc" says it is not locked, and why.
TEST(ApiJson, StatusShowsTheTimecode) {
    const Config config = defaultConfig();
    constexpr std::int64_t kS = 1'000'000'000;
    const std::int64_t mono = 1000 * kS;
    ClockSync sync{true, true, 120.0, 900.0};
    TimecodeClockSources sources{[&] { return mono; },
                                 [&] { return mono + (1'798'104'600LL * kS - mono); },
                                 [](std::int64_t) { return 0L; }, [&] { return sync; }};
    TimecodeClock clock(25, sources);
    DaemonStatus s;
    s.timecode = clock.status(nullptr);
    nlohmann::json j = statusJson(s, config, NetStats{})["timecode"];
    EXPECT_EQ(j["rate"], 25);
    EXPECT_EQ(j["source"], "clock");
    EXPECT_EQ(j["current"], "09:30:00:00");
    EXPECT_EQ(j["clock"]["synchronised"], true);
    EXPECT_EQ(j["clock"]["est_error_us"], 120.0);
    EXPECT_EQ(j["clock"]["max_error_us"], 900.0);
    EXPECT_FALSE(j.contains("warning"));
    EXPECT_FALSE(j.contains("ltc"));
    std::string metrics = metricsText(s, config, NetStats{});
    EXPECT_NE(metrics.find("facebox_clock_synchronised 1\n"), std::string::npos);
    EXPECT_NE(metrics.find("facebox_clock_error_seconds{kind=\"estimated\"} 0.00012\n"),
              std::string::npos) << metrics;
    EXPECT_EQ(metrics.find("facebox_ltc_locked"), std::string::npos);

    sync = ClockSync{true, false, 16e6, 16e6};
    TimecodeClock unsynced(25, sources);
    LtcInput ltc("hw:CARD=facebox_no_such_card", 48000, 25);  // not started: nothing decoded
    s.timecode = unsynced.status(&ltc);
    j = statusJson(s, config, NetStats{})["timecode"];
    EXPECT_EQ(j["source"], "ltc");
    EXPECT_EQ(j["using"], "clock");
    EXPECT_EQ(j["clock"]["synchronised"], false);
    EXPECT_NE(j["warning"].get<std::string>().find("not synchronised"), std::string::npos);
    EXPECT_NE(j["warning"].get<std::string>().find("no LTC decoded on hw:CARD=facebox_no_such_card"),
              std::string::npos) << j["warning"];
    EXPECT_EQ(j["ltc"]["device"], "hw:CARD=facebox_no_such_card");
    EXPECT_EQ(j["ltc"]["locked"], false);
    EXPECT_TRUE(j["ltc"]["offset_ms"].is_null());
    metrics = metricsText(s, config, NetStats{});
    EXPECT_NE(metrics.find("facebox_clock_synchronised 0\n"), std::string::npos);
    EXPECT_NE(metrics.find("facebox_ltc_locked 0\n"), std::string::npos);
}

// The status names the lens the tracked centres are undistorted with, or null.
TEST(ApiJson, StatusShowsTheLens) {
    Config config = defaultConfig();
    const DaemonStatus status;
    const NetStats net;
    EXPECT_TRUE(statusJson(status, config, net)["lens"].is_null());
    LensConfig lens;
    lens.fx = 914.0;
    lens.k1 = -0.25;
    lens.p1 = 0.001;
    config.camera.lens = lens;
    nlohmann::json j = statusJson(status, config, net)["lens"];
    EXPECT_EQ(j["model"], "pinhole");
    EXPECT_DOUBLE_EQ(j["fx"].get<double>(), 914.0);
    EXPECT_DOUBLE_EQ(j["k1"].get<double>(), -0.25);
    EXPECT_DOUBLE_EQ(j["p1"].get<double>(), 0.001);
    lens.model = LensConfig::Model::Fisheye;
    lens.k4 = 0.01;
    config.camera.lens = lens;
    j = statusJson(status, config, net)["lens"];
    EXPECT_EQ(j["model"], "fisheye");
    EXPECT_DOUBLE_EQ(j["k4"].get<double>(), 0.01);
    EXPECT_FALSE(j.contains("p1"));
}

TEST(ApiJson, LatencyPercentilesAndHistogram) {
    LatencyStats s;
    EXPECT_EQ(s.percentile(50), 0.0);
    for (int i = 1; i <= 100; ++i) s.add(i * 0.1);  // 0.1 .. 10 ms
    EXPECT_NEAR(s.percentile(50), 5.0, 0.11);
    EXPECT_NEAR(s.percentile(99), 9.9, 0.11);
    const auto c = s.cumulative();
    EXPECT_EQ(c.back(), 100U);
    EXPECT_EQ(c[0], 5U) << "<= 0.5 ms";
    EXPECT_EQ(s.count(), 100U);
    for (int i = 0; i < 5000; ++i) s.add(1.0);  // the window keeps the newest 1024
    EXPECT_DOUBLE_EQ(s.percentile(99), 1.0);
}

TEST(ApiJson, MetricsAreValidPrometheusText) {
    const Config config = defaultConfig();
    DaemonStatus s;
    s.latest = makeFrameResult(config.layout);
    s.frames = 7;
    NetStats net;
    LatencyStats latency;
    latency.add(2.0);
    net.latency = &latency;
    net.outputs.push_back({"vmc", "10.0.0.2:39539", 5, 1, ""});
    const std::string text = metricsText(s, config, net);
    EXPECT_NE(text.find("facebox_frames_total 7\n"), std::string::npos);
    EXPECT_NE(text.find("facebox_latency_seconds_bucket{le=\"+Inf\"} 1\n"), std::string::npos);
    EXPECT_NE(text.find("facebox_output_errors_total{type=\"vmc\",target=\"10.0.0.2:39539\"} 1"),
              std::string::npos);
    // Every sample line is "name{labels} value" or "name value", after its # TYPE.
    std::istringstream in(text);
    std::string line;
    while (std::getline(in, line)) {
        if (line.rfind('#', 0) == 0) continue;
        EXPECT_NE(line.find(' '), std::string::npos) << line;
        EXPECT_EQ(line.rfind("facebox_", 0), 0U) << line;
    }
}

// The status JSON's eyes (issue 13): per eye of the layout, small.
TEST(ApiJson, StatusShowsEachEye) {
    const Config config = defaultConfig();
    ASSERT_EQ(config.layout.eyes.size(), 2U);
    DaemonStatus s;
    s.latest = makeFrameResult(config.layout);
    s.latest.eyes[0].found = true;
    s.latest.eyes[0].confidence = 0.875F;
    s.latest.eyes[0].pupil = {750.25F, 295.5F};
    s.latest.eyes[0].aperture = 26.0F;
    s.latest.eyes_ns = 12'000;
    const nlohmann::json j = statusJson(s, config, NetStats{});
    ASSERT_EQ(j["eyes"].size(), 2U);
    const nlohmann::json& left = j["eyes"][0];
    EXPECT_EQ(left["side"], "left");
    EXPECT_TRUE(left["found"].get<bool>());
    EXPECT_FLOAT_EQ(left["confidence"].get<float>(), 0.875F);
    EXPECT_FLOAT_EQ(left["pupil"]["x"].get<float>(), 750.25F);
    EXPECT_FLOAT_EQ(left["pupil"]["y"].get<float>(), 295.5F);
    EXPECT_FLOAT_EQ(left["aperture"].get<float>(), 26.0F);
    EXPECT_EQ(left.size(), 10U)
        << "side, found, confidence, pupil, lids, aperture, iris, yaw, pitch: nothing more";
    EXPECT_TRUE(left.contains("upper_lid"));
    EXPECT_TRUE(left.contains("yaw"));
    EXPECT_EQ(j["eyes"][1]["side"], "right");
    EXPECT_FALSE(j["eyes"][1]["found"].get<bool>());
    EXPECT_DOUBLE_EQ(j["stages_us"]["eyes"].get<double>(), 12.0);
    // A layout without eyes: an empty list.
    Config no_eyes = config;
    no_eyes.layout.eyes.clear();
    DaemonStatus plain;
    plain.latest = makeFrameResult(no_eyes.layout);
    EXPECT_TRUE(statusJson(plain, no_eyes, NetStats{})["eyes"].empty());
}

// One host:port parser for the config and the network (issue 11; was Network.SplitHostPort).
TEST(HostPort, OneParserForConfigAndNetwork) {
    std::string error;
    const HostPortRules rules{1, false};
    auto a = parseHostPort("0.0.0.0:8080", rules, error);
    ASSERT_TRUE(a);
    EXPECT_EQ(a->host, "0.0.0.0");
    EXPECT_EQ(a->port, 8080);
    auto b = parseHostPort("[::1]:9000", rules, error);
    ASSERT_TRUE(b);
    EXPECT_EQ(b->host, "::1");
    EXPECT_EQ(b->port, 9000);
    EXPECT_EQ(parseHostPort("studio-pc", HostPortRules{39539, false}, error)->port, 39539);
    EXPECT_FALSE(parseHostPort("studio-pc", HostPortRules{std::nullopt, false}, error));
    EXPECT_EQ(error, "no port (host:port)");
    EXPECT_FALSE(parseHostPort("host:99999", rules, error));
    EXPECT_EQ(error, "bad port '99999'");
    EXPECT_FALSE(parseHostPort(":80", rules, error));
    EXPECT_FALSE(parseHostPort("::1:80", rules, error));
    EXPECT_NE(error.find("[addr]:port"), std::string::npos);
    EXPECT_FALSE(parseHostPort("h:0", rules, error));
    EXPECT_TRUE(parseHostPort("h:0", HostPortRules{std::nullopt, true}, error));
}

TEST(Network, TokenComparison) {
    EXPECT_TRUE(tokenMatches("secret", "secret"));
    EXPECT_FALSE(tokenMatches("secreT", "secret"));
    EXPECT_FALSE(tokenMatches("secret2", "secret"));
    EXPECT_FALSE(tokenMatches("", "secret"));
    EXPECT_FALSE(tokenMatches("secre", "secret"));
}

}  // namespace
}  // namespace facebox::net
