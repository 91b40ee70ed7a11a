// Takes: CSV rows and sidecar, and a take cut by SIGKILL recovered at the next start.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <sys/wait.h>
#include <unistd.h>

#include <csignal>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "../support/run_command.hpp"
#include "firmware-app/storage/takes.hpp"

namespace facebox {
namespace {

Layout twoMarkers() {
    Layout l;
    l.regions = {"face"};
    l.markers = {MarkerDef{"a", MarkerColor::Blue, {10, 10}, 20, 20, 0},
                 MarkerDef{"b", MarkerColor::Green, {30, 10}, 20, 20, 0}};
    l.groups = {{"open", 0}};
    l.blendshapes = {{"jawOpen", 0, {1, 1}}};
    return l;
}

FrameResult frameAt(int i) {
    FrameResult r;
    r.frame = static_cast<std::uint64_t>(1000 + i);
    r.timestamp_ns = 5'000'000'000LL + static_cast<std::int64_t>(i) * 33'333'333;
    r.markers = {{{10.0F + i, 10.0F}, 20.0F, false}, {{30.0F, 10.0F + i}, 20.0F, false}};
    r.weights = {0.01F * static_cast<float>(i % 100)};
    // 10:00:00:00 at 30 fps, one timecode frame a camera frame.
    r.timecode = timecodeOfDay(36'000LL * 1'000'000'000LL + i * 33'333'334LL, 30);
    return r;
}

std::vector<std::string> lines(const std::string& path) {
    std::ifstream in(path);
    std::vector<std::string> out;
    std::string line;
    while (std::getline(in, line)) out.push_back(line);
    return out;
}

nlohmann::json sidecar(const std::string& dir) {
    return nlohmann::json::parse(testing::slurp(dir + "/take.json"));
}

TEST(Takes, WritesRowsAndACompleteSidecar) {
    testing::TempDir root("takes_basic");
    const Layout l = twoMarkers();
    std::string dir;
    {
        TakeWriter w(root.path().string(), l, TakeMeta{"scene 1/take 2", "actor", "abc", "demo", 30});
        dir = w.info().path;
        EXPECT_NE(w.info().id.find("scene_1_take_2"), std::string::npos) << w.info().id;
        EXPECT_EQ(sidecar(dir).at("state"), "recording");
        for (int i = 0; i < 10; ++i) w.add(frameAt(i));
        w.close();
    }
    const auto weights = lines(dir + "/weights.csv");
    ASSERT_EQ(weights.size(), 11U);
    EXPECT_EQ(weights[0], "frame,time_s,jawOpen,timecode");
    EXPECT_EQ(weights[1], "1000,0.000000,0.00000,10:00:00:00.000");
    EXPECT_EQ(weights[10], "1009,0.300000,0.09000,10:00:00:09.000");
    const auto markers = lines(dir + "/markers.csv");
    ASSERT_EQ(markers.size(), 11U);
    EXPECT_EQ(markers[0], "frame,time_s,a_x,a_y,b_x,b_y,timecode");
    EXPECT_EQ(markers[3], "1002,0.066667,12.000,10.000,30.000,12.000,10:00:00:02.000");
    const auto j = sidecar(dir);
    EXPECT_EQ(j.at("state"), "complete");
    EXPECT_EQ(j.at("frames"), 10);
    EXPECT_EQ(j.at("profile"), "actor");
    EXPECT_EQ(j.at("fps"), 30.0);
    EXPECT_NEAR(j.at("duration_s").get<double>(), 0.3, 1e-6);
    EXPECT_GT(j.at("started_monotonic_ns").get<std::int64_t>(), 0);
    EXPECT_EQ(recoverTakes(root.path().string()).size(), 0U) << "nothing to recover";
    const auto listed = listTakes(root.path().string());
    ASSERT_EQ(listed.size(), 1U);
    EXPECT_EQ(listed[0].frames, 10);
}

// A child process records, syncs, keeps writing and is SIGKILLed: the synced rows survive,
// the torn last line is cut, the take is listed as recovered.
TEST(Takes, TakeCutBySigkillIsRecoveredAtRestart) {
    testing::TempDir root("takes_kill");
    const Layout l = twoMarkers();
    const pid_t child = ::fork();
    ASSERT_GE(child, 0);
    if (child == 0) {
        TakeWriter w(root.path().string(), l, TakeMeta{"crash", "actor", "abc", "demo", 30});
        for (int i = 0; i < 60; ++i) w.add(frameAt(i));
        w.sync();
        for (int i = 60; i < 700; ++i) w.add(frameAt(i));  // partly in the stdio buffer
        ::raise(SIGKILL);
    }
    int status = 0;
    ASSERT_EQ(::waitpid(child, &status, 0), child);
    ASSERT_TRUE(WIFSIGNALED(status));
    const auto before = listTakes(root.path().string());
    ASSERT_EQ(before.size(), 1U);
    EXPECT_EQ(before[0].state, "recording");

    const auto recovered = recoverTakes(root.path().string());
    ASSERT_EQ(recovered.size(), 1U);
    EXPECT_EQ(recovered[0].state, "recovered");
    EXPECT_GE(recovered[0].frames, 60) << "everything synced survives";
    EXPECT_LT(recovered[0].frames, 700);
    for (const char* file : {"/weights.csv", "/markers.csv"}) {
        const std::string text = testing::slurp(recovered[0].path + file);
        ASSERT_FALSE(text.empty());
        EXPECT_EQ(text.back(), '\n') << file;
        const auto rows = lines(recovered[0].path + file);
        const auto columns = std::count(rows[0].begin(), rows[0].end(), ',');
        for (const std::string& r : rows) {
            EXPECT_EQ(std::count(r.begin(), r.end(), ','), columns) << file << ": " << r;
        }
    }
    EXPECT_EQ(sidecar(recovered[0].path).at("state"), "recovered");
    // The duration is the last surviving row's time, not 0.
    const auto rows = lines(recovered[0].path + "/weights.csv");
    const double last_t = std::stod(rows.back().substr(rows.back().find(',') + 1));
    EXPECT_GT(last_t, 1.9);
    EXPECT_NEAR(recovered[0].duration_s, last_t, 1e-6);
    EXPECT_NEAR(sidecar(recovered[0].path).at("duration_s").get<double>(), last_t, 1e-6);
    EXPECT_EQ(recoverTakes(root.path().string()).size(), 0U) << "recovered once";
}

// A take killed before its first 0.5 s sync: the headers were synced when it started, so
// recovery finds a readable, empty take, never a 0-byte CSV.
TEST(Takes, HeadersAreOnTheDiskWhenTheTakeStarts) {
    testing::TempDir root("takes_header");
    const Layout l = twoMarkers();
    const pid_t child = ::fork();
    ASSERT_GE(child, 0);
    if (child == 0) {
        TakeWriter w(root.path().string(), l, TakeMeta{"early", "actor", "abc", "demo", 30});
        for (int i = 0; i < 3; ++i) w.add(frameAt(i));  // in the stdio buffer only
        ::raise(SIGKILL);
    }
    int status = 0;
    ASSERT_EQ(::waitpid(child, &status, 0), child);
    const auto recovered = recoverTakes(root.path().string());
    ASSERT_EQ(recovered.size(), 1U);
    EXPECT_EQ(recovered[0].frames, 0);
    EXPECT_EQ(recovered[0].duration_s, 0.0);
    EXPECT_EQ(lines(recovered[0].path + "/weights.csv"),
              std::vector<std::string>{"frame,time_s,jawOpen,timecode"});
    EXPECT_EQ(lines(recovered[0].path + "/markers.csv"),
              std::vector<std::string>{"frame,time_s,a_x,a_y,b_x,b_y,timecode"});
}

// An older take (or one cut in the instant between creating a file and syncing its header)
// with a 0-byte CSV gets its header back when the config is the one it was made with.
TEST(Takes, RecoveryRestoresAMissingHeaderForTheSameConfig) {
    testing::TempDir root("takes_noheader");
    const Layout l = twoMarkers();
    std::string path;
    {
        TakeWriter w(root.path().string(), l, TakeMeta{"x", "actor", "cfg1", "demo", 30});
        w.close();
        path = w.info().path;
    }
    auto cut = [&](const std::string& hash) {
        std::ofstream(path + "/weights.csv", std::ios::trunc).flush();
        std::ofstream(path + "/markers.csv", std::ios::trunc).flush();
        auto j = sidecar(path);
        j["state"] = "recording";
        j["config_hash"] = hash;
        std::ofstream(path + "/take.json") << j.dump();
    };
    cut("other");
    ASSERT_EQ(recoverTakes(root.path().string(), &l, "cfg1").size(), 1U);
    EXPECT_TRUE(lines(path + "/weights.csv").empty()) << "another config: its header is unknown";
    cut("cfg1");
    ASSERT_EQ(recoverTakes(root.path().string(), &l, "cfg1").size(), 1U);
    EXPECT_EQ(lines(path + "/weights.csv"),
              std::vector<std::string>{"frame,time_s,jawOpen,timecode"});
    EXPECT_EQ(lines(path + "/markers.csv").size(), 1U);
}

// fail() after a refused write: whole rows kept, both files equally long, the sidecar says
// why, and nothing throws.
TEST(Takes, FailKeepsWholeRowsAndSaysWhy) {
    testing::TempDir root("takes_fail");
    const Layout l = twoMarkers();
    TakeWriter w(root.path().string(), l, TakeMeta{"f", "actor", "abc", "demo", 30});
    for (int i = 0; i < 20; ++i) w.add(frameAt(i));
    w.sync();
    // A torn row, as a disk that filled in the middle of a write leaves it.
    std::ofstream(w.info().path + "/weights.csv", std::ios::app) << "1020,0.66";
    w.fail("markers.csv: write failed: No space left on device");
    EXPECT_EQ(w.info().state, "failed");
    EXPECT_EQ(w.info().frames, 20);
    EXPECT_NEAR(w.info().duration_s, 19 * 0.033333333, 1e-5);
    EXPECT_EQ(lines(w.info().path + "/weights.csv").size(), 21U);
    EXPECT_EQ(lines(w.info().path + "/markers.csv").size(), 21U);
    const auto j = sidecar(w.info().path);
    EXPECT_EQ(j.at("state"), "failed");
    EXPECT_EQ(j.at("error"), "markers.csv: write failed: No space left on device");
    w.fail("again");  // idempotent
    w.close();        // and a failed take stays failed
    EXPECT_EQ(sidecar(w.info().path).at("state"), "failed");
    const auto listed = listTakes(root.path().string());
    ASSERT_EQ(listed.size(), 1U);
    EXPECT_EQ(listed[0].error, "markers.csv: write failed: No space left on device");
    EXPECT_EQ(recoverTakes(root.path().string()).size(), 0U) << "a failed take is closed";
}

TEST(Takes, RecoveryCutsBothFilesToTheFramesBothHave) {
    testing::TempDir root("takes_uneven");
    const Layout l = twoMarkers();
    std::string path;
    {
        TakeWriter w(root.path().string(), l, TakeMeta{"uneven", "actor", "abc", "demo", 30});
        for (int i = 0; i < 10; ++i) w.add(frameAt(i));
        w.close();
        path = w.info().path;
    }
    // What a crash between the two files' writes leaves: weights one row ahead, markers with a
    // torn last line, and the sidecar still "recording".
    {
        std::ofstream(path + "/weights.csv", std::ios::app) << "10,0.333,0.5\n11,0.366,0.5\n";
        std::ofstream(path + "/markers.csv", std::ios::app) << "10,0.333,1.0,2";
        auto j = sidecar(path);
        j["state"] = "recording";
        std::ofstream(path + "/take.json") << j.dump();
    }
    const auto recovered = recoverTakes(root.path().string());
    ASSERT_EQ(recovered.size(), 1U);
    EXPECT_EQ(recovered[0].frames, 10);
    EXPECT_EQ(lines(path + "/weights.csv").size(), 11U);
    EXPECT_EQ(lines(path + "/markers.csv").size(), 11U);
}

// The Live Link Face CSV (issue 14 item 3): <Slate>_<Take>_<Subject>.csv beside the take's
// CSVs, its header and rows by Live Link Face's rules, read back here and (independently of
// this code) by tests/stage/check_llf_csv.py in the daemon's network test.
TEST(Takes, WritesALiveLinkFaceCsv) {
    testing::TempDir root("takes_llf");
    Layout l = twoMarkers();
    l.blendshapes = {{"jawOpen", 0, {1, 1}}, {"browInnerUp", 0, {1, 0}}, {"custom", 0, {0, 1}}};
    TakeMeta meta{"", "actor", "abc", "demo", 30};
    meta.slate = "Scene 4";
    meta.take_number = 7;
    meta.subject = "actor-a";
    std::string dir, name;
    {
        TakeWriter w(root.path().string(), l, meta);
        dir = w.info().path;
        name = w.info().livelink_csv;
        for (int i = 0; i < 5; ++i) {
            FrameResult f = frameAt(i);
            f.weights = {0.5F, 2.0F, 0.25F};  // browInnerUp clamped, "custom" not a Live Link name
            w.add(f);
        }
        w.close();
        EXPECT_EQ(w.info().timecode_start, "10:00:00:00");
    }
    EXPECT_EQ(name, "Scene 4_7_actor-a.csv");
    const auto rows = lines(dir + "/" + name);
    ASSERT_EQ(rows.size(), 6U);
    EXPECT_EQ(rows[0].rfind("Timecode,BlendShapeCount,EyeBlinkLeft,EyeLookDownLeft,", 0), 0U);
    EXPECT_NE(rows[0].find(",JawOpen,"), std::string::npos);
    EXPECT_EQ(rows[0].substr(rows[0].size() - 12), "RightEyeRoll");
    for (const std::string& r : rows) {
        EXPECT_EQ(std::count(r.begin(), r.end(), ','), 62) << r;  // 63 columns, every row
    }
    EXPECT_EQ(rows[1].rfind("10:00:00:00.000,61,", 0), 0U) << rows[1];
    EXPECT_EQ(rows[5].rfind("10:00:00:04.000,61,", 0), 0U) << rows[5];
    // JawOpen is value 17, BrowInnerUp 43: columns 2 + index.
    std::vector<std::string> fields;
    std::stringstream in(rows[3]);
    for (std::string f; std::getline(in, f, ',');) fields.push_back(f);
    ASSERT_EQ(fields.size(), 63U);
    EXPECT_EQ(fields[2 + 17], "0.50000");
    EXPECT_EQ(fields[2 + 43], "1.00000");
    EXPECT_EQ(fields[2 + 0], "0.00000");
    const auto j = sidecar(dir);
    EXPECT_EQ(j.at("livelink_csv"), name);
    EXPECT_EQ(j.at("slate"), "Scene 4");
    EXPECT_EQ(j.at("take_number"), 7);
    EXPECT_EQ(j.at("subject"), "actor-a");
    EXPECT_EQ(j.at("timecode_start"), "10:00:00:00");
    const auto listed = listTakes(root.path().string());
    ASSERT_EQ(listed.size(), 1U);
    EXPECT_EQ(listed[0].livelink_csv, name);
    EXPECT_EQ(listed[0].take_number, 7);
}

TEST(Takes, LiveLinkCsvNameKeepsFileNamesSafe) {
    EXPECT_EQ(liveLinkCsvName("Slate", 1, "iPhone"), "Slate_1_iPhone.csv");
    EXPECT_EQ(liveLinkCsvName("a/b:c", 12, "x\\y"), "a_b_c_12_x_y.csv");
    EXPECT_EQ(liveLinkCsvName("", 3, ""), "__3__.csv");
}

// A crash mid-take: recovery cuts the Live Link Face CSV to the rows the other two hold whole.
TEST(Takes, RecoveryCutsTheLiveLinkCsvWithTheOthers) {
    testing::TempDir root("takes_llf_kill");
    const Layout l = twoMarkers();
    const pid_t child = ::fork();
    ASSERT_GE(child, 0);
    if (child == 0) {
        TakeWriter w(root.path().string(), l, TakeMeta{"crash", "actor", "abc", "demo", 30});
        for (int i = 0; i < 50; ++i) w.add(frameAt(i));
        w.sync();
        for (int i = 50; i < 400; ++i) w.add(frameAt(i));
        ::raise(SIGKILL);
    }
    int status = 0;
    ASSERT_EQ(::waitpid(child, &status, 0), child);
    const auto recovered = recoverTakes(root.path().string());
    ASSERT_EQ(recovered.size(), 1U);
    ASSERT_FALSE(recovered[0].livelink_csv.empty());
    const auto llf = lines(recovered[0].path + "/" + recovered[0].livelink_csv);
    EXPECT_EQ(static_cast<std::int64_t>(llf.size()) - 1, recovered[0].frames);
    EXPECT_GE(recovered[0].frames, 50);
    for (const std::string& r : llf) EXPECT_EQ(std::count(r.begin(), r.end(), ','), 62);
}

}  // namespace
}  // namespace facebox
