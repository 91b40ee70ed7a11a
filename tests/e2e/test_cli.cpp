// Black-box tests of the facebox binary: help and exit codes, one-line errors for bad input,
// and a small calibrate -> replay round trip on footage drawn by the test itself.
#include <gtest/gtest.h>

#include <algorithm>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>

#include "../support/run_command.hpp"
#include "../unit/test_frames.hpp"

namespace facebox {
namespace {

using testing::CommandResult;
using testing::TempDir;

constexpr const char* kMiniConfig = R"(# two markers, one pose
[camera]
source = "demo:"
width = 64
height = 48
fps = 30

[smoothing]
filter = "none"

[[marker]]
name = "a"
color = "blue"
at = [20.0, 24.0]
window = [16, 16]
region = "face"

[[marker]]
name = "b"
color = "green"
at = [44.0, 24.0]
window = [16, 16]
region = "face"

[[group]]
name = "open"
region = "face"

[[blendshape]]
name = "jawOpen"
group = "open"
)";

// Exited (a zombie left to a non-reaping init counts as exited).
bool processGone(int pid) {
    if (::kill(pid, 0) != 0) return true;
    std::ifstream stat("/proc/" + std::to_string(pid) + "/stat");
    std::string pid_field, comm, state;
    stat >> pid_field >> comm >> state;
    return state == "Z";
}

int lineCount(const std::string& s) {
    return static_cast<int>(std::count(s.begin(), s.end(), '\n'));
}

// 30 frames: 0-9 rest, 10-19 the pose (both dots 6 px down), 20-29 half way.
void writeMiniSession(const TempDir& dir) {
    std::ofstream(dir / "facebox.toml") << kMiniConfig;
    std::ofstream out(dir / "frames.yuyv", std::ios::binary);
    testing::TestFrame f(64, 48);
    for (int i = 0; i < 30; ++i) {
        const float dy = i < 10 ? 0.0F : (i < 20 ? 6.0F : 3.0F);
        f.clear();
        f.draw({{20.0F, 24.0F + dy}, 3.5, testing::kBluePaint});
        f.draw({{44.0F, 24.0F + dy}, 3.5, testing::kGreenPaint});
        f.view(static_cast<std::uint64_t>(i));
        out.write(reinterpret_cast<const char*>(f.yuyv().data()),
                  static_cast<std::streamsize>(f.yuyv().size()));
    }
}

// `facebox calibrate` on the mini session (writeMiniSession) with `config`, into `out`.
CommandResult calibrateMini(const TempDir& dir, const std::string& config, const std::string& out) {
    return testing::facebox("calibrate --config " + (dir / config) + " --input yuyv:" +
                            (dir / "frames.yuyv") + "@64x48 --rest 0-9 --pose open=10-19 --out " +
                            (dir / out));
}

std::vector<std::vector<double>> readCsv(const std::string& path, std::string* header) {
    std::ifstream in(path);
    std::string line;
    std::getline(in, line);
    if (header != nullptr) *header = line;
    std::vector<std::vector<double>> rows;
    while (std::getline(in, line)) {
        std::vector<double> row;
        std::stringstream s(line);
        std::string cell;
        while (std::getline(s, cell, ',')) row.push_back(std::stod(cell));
        rows.push_back(row);
    }
    return rows;
}

TEST(Cli, NoCommandIsAUsageError) {
    const CommandResult r = testing::facebox("");
    EXPECT_EQ(r.exit_code, 2);
}

TEST(Cli, HelpOnEveryCommand) {
    const CommandResult top = testing::facebox("--help");
    EXPECT_EQ(top.exit_code, 0);
    for (const char* cmd : {"run", "calibrate", "replay", "check-config", "synth", "lens"}) {
        EXPECT_NE(top.out.find(cmd), std::string::npos) << cmd;
        const CommandResult r = testing::facebox(std::string(cmd) + " --help");
        EXPECT_EQ(r.exit_code, 0) << cmd;
        EXPECT_NE(r.out.find("--help"), std::string::npos) << cmd;
    }
    EXPECT_NE(testing::facebox("calibrate --help").out.find("--pose"), std::string::npos);
}

TEST(Cli, UnknownOptionIsAUsageError) {
    EXPECT_EQ(testing::facebox("replay --bogus").exit_code, 2);
    EXPECT_EQ(testing::facebox("calibrate --config x.toml").exit_code, 2);  // missing options
}

TEST(Cli, MissingConfigIsOneLineError) {
    const CommandResult r = testing::facebox("check-config /nonexistent/facebox.toml");
    EXPECT_EQ(r.exit_code, 1);
    EXPECT_EQ(lineCount(r.err), 1) << r.err;
    EXPECT_NE(r.err.find("/nonexistent/facebox.toml"), std::string::npos) << r.err;
}

TEST(Cli, CalibrateRejectsBadRangesAndGroups) {
    TempDir dir("cli_ranges");
    writeMiniSession(dir);
    const std::string base = "calibrate --config " + (dir / "facebox.toml") +
                             " --input yuyv:" + (dir / "frames.yuyv") + "@64x48 --out " +
                             (dir / "p.json") + " ";
    struct Case {
        std::string args, message;
    };
    const Case cases[] = {
        {"--rest 0-9 --pose open=30-10", "first frame 30 is after last frame 10"},
        {"--rest 9-0 --pose open=10-19", "first frame 9 is after last frame 0"},
        {"--rest 0-x --pose open=10-19", "expected a frame range"},
        {"--rest 0-9 --pose open", "expected GROUP=FIRST-LAST"},
        {"--rest 0-9 --pose smile=10-19", "unknown group \"smile\""},
        {"--rest 0-9 --pose open=10-19 --pose open=20-29", "given twice"},
        {"--rest 0-9 --pose open=10-40", "the input has only 30 frames"},
    };
    for (const Case& c : cases) {
        const CommandResult r = testing::facebox(base + c.args + " -q");
        EXPECT_EQ(r.exit_code, 1) << c.args;
        EXPECT_EQ(lineCount(r.err), 1) << c.args << ": " << r.err;
        EXPECT_NE(r.err.find(c.message), std::string::npos) << c.args << ": " << r.err;
        EXPECT_FALSE(std::filesystem::exists(dir / "p.json")) << c.args;
    }
}

TEST(Cli, CalibrateThenReplayRecoversWeights) {
    TempDir dir("cli_roundtrip");
    writeMiniSession(dir);
    const std::string input = " --input yuyv:" + (dir / "frames.yuyv") + "@64x48";
    CommandResult r = testing::facebox("calibrate --config " + (dir / "facebox.toml") + input +
                                       " --rest 0-9 --pose open=10-19 --out " + (dir / "p.json"));
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_NE(r.err.find("calibrate: 20/20 frames"), std::string::npos) << r.err;
    r = testing::facebox("replay --config " + (dir / "facebox.toml") + " --profile " +
                         (dir / "p.json") + input + " --out " + (dir / "w.csv") + " --markers " +
                         (dir / "m.csv"));
    ASSERT_EQ(r.exit_code, 0) << r.err;
    std::string header;
    const auto w = readCsv(dir / "w.csv", &header);
    EXPECT_EQ(header, "frame,time_s,jawOpen");
    ASSERT_EQ(w.size(), 30U);
    for (int i = 0; i < 30; ++i) {
        const double expect = i < 10 ? 0.0 : (i < 20 ? 1.0 : 0.5);
        EXPECT_EQ(w[i][0], i);
        EXPECT_NEAR(w[i][1], i / 30.0, 1e-5);
        EXPECT_NEAR(w[i][2], expect, 0.02) << "frame " << i;
    }
    const auto m = readCsv(dir / "m.csv", &header);
    EXPECT_EQ(header, "frame,time_s,a_x,a_y,b_x,b_y");
    ASSERT_EQ(m.size(), 30U);
    EXPECT_NEAR(m[15][3], 30.0, 0.1);
    EXPECT_NEAR(m[15][5], 30.0, 0.1);
}

// `facebox bench --json`: the stages, the naive pipeline, the floor and the bytes the tracker
// read, consistent with each other (what is fast enough is for the benchmark to say, not this).
TEST(Cli, BenchJsonHasItsFigures) {
    TempDir dir("cli_bench");
    writeMiniSession(dir);
    const std::string input = " --input yuyv:" + (dir / "frames.yuyv") + "@64x48";
    CommandResult r = calibrateMini(dir, "facebox.toml", "p.json");
    ASSERT_EQ(r.exit_code, 0) << r.err;
    r = testing::facebox("bench --json --frames 20 --config " + (dir / "facebox.toml") +
                         " --profile " + (dir / "p.json") + input);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const auto j = nlohmann::json::parse(r.out);
    EXPECT_EQ(j.at("frames").get<int>(), 20);
    for (const char* stage : {"track", "eyes", "smooth", "solve"}) {
        EXPECT_GE(j.at("stages").at(stage).at("median_us").get<double>(), 0.0) << stage;
    }
    const double total = j.at("total").at("median_us").get<double>();
    const double naive = j.at("opencv_naive").at("median_us").get<double>();
    EXPECT_GT(total, 0.0);
    EXPECT_NEAR(j.at("speedup").get<double>(), naive / total, 1e-6 * naive / total);
    EXPECT_GE(j.at("speedup_without_eyes").get<double>(), j.at("speedup").get<double>() * 0.999);
    // Two 16x16 windows in YUYV: 1024 bytes; the tracker's dot-sized windows read less.
    EXPECT_EQ(j.at("floor").at("window_bytes").get<double>(), 1024.0);
    const auto& read = j.at("track_bytes_read");
    EXPECT_GT(read.at("median").get<double>(), 0.0);
    EXPECT_LE(read.at("of_windows").get<double>(), 1.0);
    // The floor of the windows the tracker read, measured: at least one window a marker a
    // frame, every one listed, and the ratio is the track median over it.
    EXPECT_GT(read.at("floor_us").get<double>(), 0.0);
    EXPECT_GE(read.at("windows").get<double>(), 2.0);
    EXPECT_EQ(read.at("windows_not_listed").get<int>(), 0);
    EXPECT_NEAR(read.at("track_over_floor").get<double>(),
                j.at("stages").at("track").at("median_us").get<double>() /
                    read.at("floor_us").get<double>(),
                1e-6 * read.at("track_over_floor").get<double>());
}

// A profile records the [camera.lens] it was calibrated through: used through another lens
// (or none) it is refused with both named, as a profile of another layout is.
TEST(Cli, AProfileIsNotUsedThroughAnotherLens) {
    TempDir dir("cli_lens_profile");
    writeMiniSession(dir);
    const std::string lens_block =
        "\n[camera.lens]\nmodel = \"pinhole\"\nfx = 60\nfy = 60\ncx = 32\ncy = 24\nk1 = -0.1\n";
    {
        std::string toml = kMiniConfig;
        toml.insert(toml.find("\n[smoothing]"), lens_block);
        std::ofstream(dir / "lens.toml") << toml;
    }
    const std::string input = " --input yuyv:" + (dir / "frames.yuyv") + "@64x48";
    CommandResult r = calibrateMini(dir, "lens.toml", "p.json");
    ASSERT_EQ(r.exit_code, 0) << r.err;
    std::ifstream in(dir / "p.json");
    const auto j = nlohmann::json::parse(in);
    ASSERT_TRUE(j.contains("lens"));
    const std::string recorded = j.at("lens").get<std::string>();
    EXPECT_EQ(recorded.rfind("pinhole fx=60 fy=60 cx=32 cy=24 k1=-0.1 ", 0), 0U) << recorded;
    r = testing::facebox("replay --config " + (dir / "lens.toml") + " --profile " +
                         (dir / "p.json") + input + " --out " + (dir / "w.csv"));
    EXPECT_EQ(r.exit_code, 0) << r.err;
    r = testing::facebox("replay --config " + (dir / "facebox.toml") + " --profile " +
                         (dir / "p.json") + input + " --out " + (dir / "w2.csv"));
    EXPECT_NE(r.exit_code, 0);
    EXPECT_NE(r.err.find("calibrated through another lens correction than the config's"),
              std::string::npos) << r.err;
    EXPECT_NE(r.err.find("the config has none"), std::string::npos) << r.err;
    EXPECT_EQ(lineCount(r.err), 1) << r.err;
    EXPECT_FALSE(std::filesystem::exists(dir / "w2.csv"));
    // A profile without the record (older than it) is not checked.
    r = calibrateMini(dir, "facebox.toml", "plain.json");
    ASSERT_EQ(r.exit_code, 0) << r.err;
    {
        std::ifstream pin(dir / "plain.json");
        auto old = nlohmann::json::parse(pin);
        EXPECT_EQ(old.at("lens"), "none");
        old.erase("lens");
        std::ofstream(dir / "old.json") << old.dump();
    }
    r = testing::facebox("replay --config " + (dir / "lens.toml") + " --profile " +
                         (dir / "old.json") + input + " --out " + (dir / "w3.csv"));
    EXPECT_EQ(r.exit_code, 0) << r.err;
}

TEST(Cli, ReplayOfTruncatedInputWritesNothing) {
    TempDir dir("cli_truncated");
    writeMiniSession(dir);
    ASSERT_EQ(testing::facebox("calibrate -q --config " + (dir / "facebox.toml") + " --input yuyv:" +
                               (dir / "frames.yuyv") + "@64x48 --rest 0-9 --pose open=10-19 --out " +
                               (dir / "p.json"))
                  .exit_code,
              0);
    std::filesystem::resize_file(dir / "frames.yuyv", 64 * 48 * 2 * 29 + 1000);
    const CommandResult r = testing::facebox(
        "replay -q --config " + (dir / "facebox.toml") + " --profile " + (dir / "p.json") +
        " --input yuyv:" + (dir / "frames.yuyv") + "@64x48 --out " + (dir / "w.csv"));
    EXPECT_EQ(r.exit_code, 1);
    EXPECT_EQ(lineCount(r.err), 1) << r.err;
    EXPECT_NE(r.err.find("frame 29 is truncated"), std::string::npos) << r.err;
    EXPECT_FALSE(std::filesystem::exists(dir / "w.csv"));
    EXPECT_FALSE(std::filesystem::exists(dir / "w.csv.partial"));
}

TEST(Cli, ReplayRejectsWrongFrameSizeAndForeignProfile) {
    TempDir dir("cli_size");
    writeMiniSession(dir);
    ASSERT_EQ(testing::facebox("calibrate -q --config " + (dir / "facebox.toml") + " --input yuyv:" +
                               (dir / "frames.yuyv") + "@64x48 --rest 0-9 --pose open=10-19 --out " +
                               (dir / "p.json"))
                  .exit_code,
              0);
    CommandResult r = testing::facebox("replay -q --config " + (dir / "facebox.toml") +
                                       " --profile " + (dir / "p.json") + " --input yuyv:" +
                                       (dir / "frames.yuyv") + "@32x96 --out " + (dir / "w.csv"));
    EXPECT_EQ(r.exit_code, 1);
    EXPECT_NE(r.err.find("frames are 32x96"), std::string::npos) << r.err;
    // A profile made for another layout is refused, naming what differs.
    std::string other = kMiniConfig;
    other.replace(other.find("name = \"b\""), 10, "name = \"c\"");
    std::ofstream(dir / "other.toml") << other;
    r = testing::facebox("replay -q --config " + (dir / "other.toml") + " --profile " +
                         (dir / "p.json") + " --input yuyv:" + (dir / "frames.yuyv") +
                         "@64x48 --out " + (dir / "w.csv"));
    EXPECT_EQ(r.exit_code, 1);
    EXPECT_NE(r.err.find("\"c\""), std::string::npos) << r.err;
    EXPECT_FALSE(std::filesystem::exists(dir / "w.csv"));
}

TEST(Cli, RunDemoPrintsWeightsAndStopsOnSigterm) {
    TempDir dir("cli_run");
    const std::string out = dir / "run.out";
    // Background run; SIGTERM after it has printed frames.
    const std::string cmd = std::string(FACEBOX_BIN) + " run --demo --print --listen 127.0.0.1:0 >" + out + " 2>" +
                            (dir / "run.err") + " & echo $! >" + (dir / "pid");
    ASSERT_EQ(std::system(cmd.c_str()), 0);
    int pid = 0;
    for (int i = 0; i < 50 && pid == 0; ++i) {
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
        std::ifstream(dir / "pid") >> pid;
    }
    ASSERT_GT(pid, 0);
    bool moved = false;
    for (int i = 0; i < 600 && !moved; ++i) {  // calibrating the demo takes a few seconds
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
        const std::string text = testing::slurp(out);
        moved = lineCount(text) > 40 && text.find("jawOpen") != std::string::npos;
    }
    ::kill(pid, SIGTERM);
    bool gone = false;
    for (int i = 0; i < 40 && !gone; ++i) {
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
        gone = processGone(pid);
    }
    EXPECT_TRUE(moved) << testing::slurp(dir / "run.err");
    EXPECT_TRUE(gone) << "still running 2 s after SIGTERM";
    if (!gone) ::kill(pid, SIGKILL);
    EXPECT_NE(testing::slurp(dir / "run.err").find("stopped after"), std::string::npos);
}

// The build machines have no cameras and no GPIO: every section says so, and that is exit 0.
// `facebox lens`: the block goes to stdout, errors are one line and exit 1 (the measurement
// itself: tests/unit/test_lens.cpp).
TEST(Cli, LensOnFootageWithoutABoardSaysSo) {
    TempDir dir("lens");
    writeMiniSession(dir);
    const CommandResult help = testing::facebox("lens --help");
    EXPECT_EQ(help.exit_code, 0);
    EXPECT_NE(help.out.find("[camera.lens]"), std::string::npos) << help.out;
    EXPECT_NE(help.out.find("--square"), std::string::npos) << help.out;
    const CommandResult r = testing::facebox("lens --input yuyv:" + (dir / "frames.yuyv") +
                                             "@64x48 --board 9x6 --square 20 --every 1 -q");
    EXPECT_EQ(r.exit_code, 1);
    EXPECT_TRUE(r.out.empty()) << r.out;
    EXPECT_NE(r.err.find("facebox: no 9x6 board found in any of the 30 frames checked"),
              std::string::npos)
        << r.err;
    EXPECT_EQ(lineCount(r.err), 1) << r.err;
    EXPECT_EQ(testing::facebox("lens --input x.yuyv").exit_code, 2);  // --square is required
}

TEST(Cli, DevicesWithNoneFound) {
    if (std::filesystem::exists("/dev/video0")) GTEST_SKIP() << "this machine has a camera";
    const CommandResult r = testing::facebox("devices");
    EXPECT_EQ(r.exit_code, 0) << r.err;
    EXPECT_NE(r.out.find("no V4L2 devices (/dev/video*)"), std::string::npos) << r.out;
    EXPECT_NE(testing::facebox("devices --help").out.find("--json"), std::string::npos);
}

TEST(Cli, DevicesJsonHasTheFourArrays) {
    const CommandResult r = testing::facebox("devices --json");
    EXPECT_EQ(r.exit_code, 0) << r.err;
    const nlohmann::json j = nlohmann::json::parse(r.out, nullptr, false);
    ASSERT_FALSE(j.is_discarded()) << r.out;
    for (const char* key : {"v4l2", "libcamera", "usb", "gpio"}) {
        ASSERT_TRUE(j.contains(key) && j[key].is_array()) << key << ": " << r.out;
    }
}

}  // namespace
}  // namespace facebox
