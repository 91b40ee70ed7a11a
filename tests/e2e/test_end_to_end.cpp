// End to end on synthetic footage with ground truth, through the real binary:
//   facebox synth -> facebox calibrate -> facebox replay, compared with the truth CSVs.
// Targets (issue 2): marker RMSE < 0.25 px, weight RMSE < 0.03 at noise sigma = 3.
// And: a calibration in which two groups were posed almost identically names that pair.
#include <algorithm>
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <cmath>
#include <fstream>
#include <iostream>
#include <sstream>

#include "../support/run_command.hpp"
#include "firmware-app/config/default_config.hpp"
#include "hal/synth/session.hpp"

#include "../support/numeric_csv.hpp"

namespace facebox {
namespace {

using testing::CommandResult;
using testing::TempDir;

using testing::Csv;

Csv readCsv(const std::filesystem::path& path) { return testing::readCsv(path.string()); }

std::string oneLine(std::string s) {
    for (char& c : s) c = (c == '\n') ? ' ' : c;
    return s;
}

TEST(EndToEnd, SynthCalibrateReplayMatchesTruth) {
    TempDir dir("e2e_accuracy");
    CommandResult r = testing::facebox("synth --out " + dir.path().string() +
                                       " --frames 1100 --seed 11 --noise 3");
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const std::string input = " --input yuyv:" + (dir / "frames.yuyv") + "@1280x720";
    const std::string config = " --config " + (dir / "facebox.toml");
    r = testing::facebox("calibrate -q" + config + input + " " +
                         oneLine(testing::slurp(dir / "calibration.txt")) + " --out " +
                         (dir / "actor.json"));
    ASSERT_EQ(r.exit_code, 0) << r.err;
    std::cout << r.out;
    EXPECT_EQ(r.out.find("PARALLEL"), std::string::npos) << "default layout poses are distinct";
    EXPECT_EQ(r.out.find("eye"), std::string::npos) << "no eye warning: " << r.out;
    // The eye steps come all seven or not at all.
    {
        const std::string args = oneLine(testing::slurp(dir / "calibration.txt"));
        const std::string without_squint = args.substr(0, args.find("--pose eyes_squint"));
        const CommandResult partial = testing::facebox("calibrate -q" + config + input + " " +
                                                       without_squint + " --out " +
                                                       (dir / "partial.json"));
        EXPECT_EQ(partial.exit_code, 1);
        EXPECT_NE(partial.err.find("no --pose for eye step(s): eyes_squint"), std::string::npos)
            << partial.err;
    }
    r = testing::facebox("replay -q" + config + " --profile " + (dir / "actor.json") + input +
                         " --out " + (dir / "w.csv") + " --markers " + (dir / "m.csv"));
    ASSERT_EQ(r.exit_code, 0) << r.err;

    const Csv truth_w = readCsv(dir / "truth_weights.csv");
    const Csv truth_m = readCsv(dir / "truth_markers.csv");
    const Csv w = readCsv(dir / "w.csv");
    const Csv m = readCsv(dir / "m.csv");
    // The blendshapes as the truth has them, then the eyes' 14 channels and 4 angles.
    ASSERT_EQ(w.header.size(), truth_w.header.size() + 18);
    ASSERT_EQ(std::vector<std::string>(w.header.begin(),
                                       w.header.begin() + static_cast<std::ptrdiff_t>(truth_w.header.size())),
              truth_w.header);
    EXPECT_EQ(w.header[truth_w.header.size()], "eyeBlinkLeft");
    EXPECT_EQ(w.header.back(), "rightEyePitch");
    ASSERT_EQ(m.header, truth_m.header);
    ASSERT_EQ(w.rows.size(), 1100U);
    ASSERT_EQ(truth_w.rows.size(), 1100U);
    ASSERT_EQ(m.rows.size(), truth_m.rows.size());

    // Markers: tracked positions against the rendered centres, every frame.
    double se = 0;
    std::size_t n = 0;
    for (std::size_t f = 0; f < m.rows.size(); ++f) {
        for (std::size_t c = 2; c < m.header.size(); ++c) {
            const double d = m.rows[f][c] - truth_m.rows[f][c];
            se += d * d;
            n += (c % 2 == 0) ? 1 : 0;  // one marker per x, y pair
        }
    }
    const double marker_rmse = std::sqrt(se / static_cast<double>(n));

    // Weights over the performance segment.
    const auto session = nlohmann::json::parse(testing::slurp(dir / "session.json"));
    const int start = session.at("schedule").at("performance_start").get<int>();
    ASSERT_GT(start, 0);
    ASSERT_LT(start, 1000);
    se = 0;
    n = 0;
    double worst = 0;
    std::string worst_name;
    for (std::size_t c = 2; c < truth_w.header.size(); ++c) {
        double se_c = 0;
        for (std::size_t f = static_cast<std::size_t>(start); f < w.rows.size(); ++f) {
            const double d = w.rows[f][c] - truth_w.rows[f][c];
            se_c += d * d;
        }
        const double rmse_c = std::sqrt(se_c / static_cast<double>(w.rows.size() - start));
        if (rmse_c > worst) {
            worst = rmse_c;
            worst_name = w.header[c];
        }
        se += se_c;
        n += w.rows.size() - start;
    }
    const double weight_rmse = std::sqrt(se / static_cast<double>(n));
    std::cout << "marker RMSE " << marker_rmse << " px, weight RMSE " << weight_rmse
              << " (worst blendshape " << worst_name << " " << worst << ")\n";
    EXPECT_LT(marker_rmse, 0.25);
    EXPECT_LT(weight_rmse, 0.03);

    // The eyes, calibrated by the eye steps of calibration.txt: the channels and angles of the
    // replay's CSV against truth_eyes.csv, which names its columns the same.
    const Csv truth_e = readCsv(dir / "truth_eyes.csv");
    ASSERT_EQ(truth_e.rows.size(), w.rows.size());
    double blink_se = 0, look_se = 0, angle_se = 0;
    int blink_n = 0, look_n = 0, angle_n = 0;
    for (std::size_t c = truth_w.header.size(); c < w.header.size(); ++c) {
        const auto it = std::find(truth_e.header.begin(), truth_e.header.end(), w.header[c]);
        ASSERT_NE(it, truth_e.header.end()) << w.header[c];
        const auto tc = static_cast<std::size_t>(it - truth_e.header.begin());
        const std::string& name = w.header[c];
        for (std::size_t f = static_cast<std::size_t>(start); f < w.rows.size(); ++f) {
            const double d = w.rows[f][c] - truth_e.rows[f][tc];
            if (name.rfind("eyeBlink", 0) == 0) {
                blink_se += d * d;
                ++blink_n;
            } else if (name.rfind("eyeLook", 0) == 0) {
                look_se += d * d;
                ++look_n;
            } else if (name.find("EyeYaw") != std::string::npos ||
                       name.find("EyePitch") != std::string::npos) {
                angle_se += d * d;
                ++angle_n;
            }
        }
    }
    const double blink_rmse = std::sqrt(blink_se / blink_n);
    const double look_rmse = std::sqrt(look_se / look_n);
    const double angle_rms_deg = std::sqrt(angle_se / angle_n) * 57.29578;
    std::cout << "eyes: eyeBlink RMSE " << blink_rmse << ", eyeLook* RMSE " << look_rmse
              << ", angles RMS " << angle_rms_deg << " deg\n";
    EXPECT_LT(blink_rmse, 0.08);
    EXPECT_LT(look_rmse, 0.05);
    EXPECT_LT(angle_rms_deg, 2.5);  // blinks included: the gaze is held through them
}

// Footage in which the actor posed "funnel" exactly like "pucker": calibrate must name them.
TEST(EndToEnd, NearlyIdenticalPosesAreNamed) {
    TempDir dir("e2e_parallel");
    const Config config = defaultConfig();
    const Layout& layout = config.layout;
    SynthOptions so;
    so.width = config.camera.width;
    so.height = config.camera.height;
    so.performance_frames = 0;
    SynthSession session(layout, so);
    const SynthSchedule& s = session.schedule();
    const int pucker = layout.groupIndex("pucker");
    const int funnel = layout.groupIndex("funnel");
    ASSERT_GE(pucker, 0);
    ASSERT_GE(funnel, 0);

    std::vector<float> weights(layout.blendshapes.size());
    std::vector<Vec2> markers(layout.markers.size());
    std::vector<std::uint8_t> frame(static_cast<std::size_t>(so.width) * so.height * 2);
    std::ofstream out(dir / "frames.yuyv", std::ios::binary);
    const int last = s.groups.back().last;
    for (int i = 0; i <= last; ++i) {
        int source = i;
        // Funnel's segment (ramps included, so the motion stays trackable) replays pucker's,
        // 0.2 px off: two poses the solver cannot tell apart.
        const int ramp = so.ramp_frames;
        if (i >= s.groups[funnel].first - ramp && i <= s.groups[funnel].last + ramp) {
            source = s.groups[pucker].first + (i - s.groups[funnel].first);
        }
        session.truth(source, weights, markers);
        if (source != i) {
            for (Vec2& p : markers) p = p + Vec2{0.2F, -0.1F};
        }
        session.renderMarkers(markers, i, frame);
        out.write(reinterpret_cast<const char*>(frame.data()),
                  static_cast<std::streamsize>(frame.size()));
    }
    out.close();
    std::ofstream(dir / "facebox.toml") << defaultConfigText();
    std::string ranges = "--rest " + std::to_string(s.rest.first) + "-" + std::to_string(s.rest.last);
    for (std::size_t g = 0; g < layout.groups.size(); ++g) {
        ranges += " --pose " + layout.groups[g].name + "=" + std::to_string(s.groups[g].first) +
                  "-" + std::to_string(s.groups[g].last);
    }
    const CommandResult r = testing::facebox(
        "calibrate -q --config " + (dir / "facebox.toml") + " --input yuyv:" +
        (dir / "frames.yuyv") + "@1280x720 " + ranges + " --out " + (dir / "p.json"));
    ASSERT_EQ(r.exit_code, 0) << r.err;
    std::cout << r.out;
    EXPECT_NE(r.out.find("PARALLEL pair in \"lower\": mouthPucker / mouthFunnel"), std::string::npos)
        << r.out;
    const auto profile = nlohmann::json::parse(testing::slurp(dir / "p.json"));
    bool named = false;
    for (const auto& w : profile.at("quality").at("warnings")) {
        const std::string text = w.get<std::string>();
        named = named || (text.find("mouthPucker") != std::string::npos &&
                          text.find("mouthFunnel") != std::string::npos);
    }
    EXPECT_TRUE(named) << profile.at("quality").dump(1);
}

}  // namespace
}  // namespace facebox
