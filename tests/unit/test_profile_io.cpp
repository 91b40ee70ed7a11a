// Profile files (firmware-app/storage/profile_io.cpp): round trip, atomic replacement (a failure or
// crash before the rename leaves the old profile intact and no temp file), load errors, and
// the check that a profile fits the configured layout.
#include <gtest/gtest.h>

#include <sys/stat.h>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>

#include "firmware-app/config/config.hpp"
#include "firmware-app/storage/profile_io.hpp"
#include "pipeline/eye_solver.hpp"
#include "pipeline/calibration.hpp"
#include "pipeline/error.hpp"

namespace facebox {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::ordered_json;

constexpr const char* kLayoutToml = R"(
[[marker]]
name = "brow_l"
color = "green"
at = [100, 100]
region = "upper"
[[marker]]
name = "brow_r"
color = "green"
at = [200, 100]
region = "upper"
[[marker]]
name = "jaw"
color = "blue"
at = [150, 300]
region = "lower"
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
name = "jawOpen"
group = "jaw_open"
)";

Layout testLayout(const std::string& toml = kLayoutToml) {
    return parseConfig(toml, "t.toml").layout;
}

Profile testProfile(const Layout& layout) {
    Profile p;
    p.name = "actor";
    p.created_utc = "2024-05-01T12:00:00Z";
    p.layout_fingerprint = layoutFingerprint(layout);
    p.markers = {"brow_l", "brow_r", "jaw"};
    p.groups = {"brows_up", "jaw_open"};
    p.rest = {{100.25F, 100.5F}, {200.1F, 99.9F}, {150.0F, 300.0F}};
    p.poses = {{{100.0F, 90.0F}, {200.0F, 90.5F}, {150.0F, 300.0F}},
               {{100.0F, 100.0F}, {200.0F, 100.0F}, {150.0F, 330.75F}}};
    p.quality.regions = {{"upper", 2, 1, 1.0, 14.2},
                         {"lower", 1, 1, std::numeric_limits<double>::infinity(), 0.0}};
    p.quality.pairs = {{"upper", "browInnerUp", "browOuterUp", 0.97},
                       {"lower", "jawLeft", "jawRight", -0.99}};
    p.quality.warnings = {"browInnerUp and browOuterUp are nearly parallel"};
    return p;
}

class TempDir {
  public:
    TempDir()
        : path_(fs::temp_directory_path() / ("facebox_profile_" + std::to_string(::getpid()))) {
        fs::remove_all(path_);
        fs::create_directories(path_);
    }
    ~TempDir() {
        ::chmod(path_.c_str(), 0755);
        fs::remove_all(path_);
    }
    [[nodiscard]] const fs::path& path() const { return path_; }
    [[nodiscard]] std::vector<std::string> entries() const {
        std::vector<std::string> names;
        for (const auto& e : fs::directory_iterator(path_))
            names.push_back(e.path().filename().string());
        std::sort(names.begin(), names.end());
        return names;
    }

  private:
    fs::path path_;
};

std::string readFile(const fs::path& path) {
    std::ifstream in(path, std::ios::binary);
    std::ostringstream s;
    s << in.rdbuf();
    return s.str();
}

void expectSameProfile(const Profile& a, const Profile& b) {
    EXPECT_EQ(a.name, b.name);
    EXPECT_EQ(a.created_utc, b.created_utc);
    EXPECT_EQ(a.layout_fingerprint, b.layout_fingerprint);
    EXPECT_EQ(a.markers, b.markers);
    EXPECT_EQ(a.groups, b.groups);
    ASSERT_EQ(a.rest.size(), b.rest.size());
    for (std::size_t i = 0; i < a.rest.size(); ++i) {
        EXPECT_EQ(a.rest[i].x, b.rest[i].x);  // bit-exact: floats survive the decimal text
        EXPECT_EQ(a.rest[i].y, b.rest[i].y);
    }
    ASSERT_EQ(a.poses.size(), b.poses.size());
    for (std::size_t g = 0; g < a.poses.size(); ++g) {
        ASSERT_EQ(a.poses[g].size(), b.poses[g].size());
        for (std::size_t i = 0; i < a.poses[g].size(); ++i) {
            EXPECT_EQ(a.poses[g][i].x, b.poses[g][i].x);
            EXPECT_EQ(a.poses[g][i].y, b.poses[g][i].y);
        }
    }
    ASSERT_EQ(a.quality.regions.size(), b.quality.regions.size());
    for (std::size_t i = 0; i < a.quality.regions.size(); ++i) {
        EXPECT_EQ(a.quality.regions[i].region, b.quality.regions[i].region);
        EXPECT_EQ(a.quality.regions[i].markers, b.quality.regions[i].markers);
        EXPECT_EQ(a.quality.regions[i].blendshapes, b.quality.regions[i].blendshapes);
        EXPECT_EQ(a.quality.regions[i].condition, b.quality.regions[i].condition);
        EXPECT_EQ(a.quality.regions[i].sigma_min, b.quality.regions[i].sigma_min);
    }
    ASSERT_EQ(a.quality.pairs.size(), b.quality.pairs.size());
    for (std::size_t i = 0; i < a.quality.pairs.size(); ++i) {
        EXPECT_EQ(a.quality.pairs[i].region, b.quality.pairs[i].region);
        EXPECT_EQ(a.quality.pairs[i].a, b.quality.pairs[i].a);
        EXPECT_EQ(a.quality.pairs[i].b, b.quality.pairs[i].b);
        EXPECT_EQ(a.quality.pairs[i].cosine, b.quality.pairs[i].cosine);
    }
    EXPECT_EQ(a.quality.warnings, b.quality.warnings);
}

TEST(ProfileIo, RoundTrip) {
    TempDir dir;
    const std::string path = (dir.path() / "actor.json").string();
    const Profile original = testProfile(testLayout());
    saveProfile(original, path);
    expectSameProfile(loadProfile(path), original);
    EXPECT_EQ(dir.entries(), std::vector<std::string>{"actor.json"});  // no temp left
    struct stat st {};
    ASSERT_EQ(::stat(path.c_str(), &st), 0);
    EXPECT_EQ(st.st_mode & 0777, 0644U);
}

TEST(ProfileIo, FileFormat) {
    const Json j = Json::parse(profileToJson(testProfile(testLayout())));
    EXPECT_EQ(j["format"], "facebox-profile");
    EXPECT_EQ(j["version"], 1);
    EXPECT_EQ(j["markers"], Json({"brow_l", "brow_r", "jaw"}));
    EXPECT_EQ(j["rest"][1], Json({200.1, 99.9}));  // shortest decimal of the float
    EXPECT_EQ(j["poses"]["jaw_open"][2], Json({150.0, 330.75}));
    EXPECT_TRUE(j["quality"]["regions"][1]["condition"].is_null());  // infinity
    EXPECT_EQ(j["quality"]["pairs"][0]["kind"], "parallel");
    EXPECT_EQ(j["quality"]["pairs"][1]["kind"], "opposing");
    // One point per line keeps profiles readable and diffable.
    EXPECT_NE(profileToJson(testProfile(testLayout())).find("\n    [200.1,99.9],\n"),
              std::string::npos);
}

TEST(ProfileIo, EmptyCreatedTimeIsFilledIn) {
    Profile p = testProfile(testLayout());
    p.created_utc.clear();
    const Profile back = profileFromJson(profileToJson(p), "P.json");
    ASSERT_EQ(back.created_utc.size(), 20U) << back.created_utc;  // 2024-05-01T12:00:00Z
    EXPECT_EQ(back.created_utc[10], 'T');
    EXPECT_EQ(back.created_utc.back(), 'Z');
}

TEST(ProfileIo, NonFinitePositionIsNotSaved) {
    TempDir dir;
    Profile p = testProfile(testLayout());
    p.poses[1][2].x = std::numeric_limits<float>::quiet_NaN();
    EXPECT_THROW(saveProfile(p, (dir.path() / "p.json").string()), Error);
    EXPECT_TRUE(dir.entries().empty());
}

TEST(ProfileIo, CrashBeforeRenameKeepsOldProfile) {
    TempDir dir;
    const std::string path = (dir.path() / "actor.json").string();
    const Layout layout = testLayout();
    Profile old_profile = testProfile(layout);
    old_profile.name = "old";
    saveProfile(old_profile, path);
    const std::string old_bytes = readFile(path);

    Profile new_profile = testProfile(layout);
    new_profile.name = "new";
    std::string temp_seen;
    setProfileSaveHookForTest([&](const std::string& temp) {
        temp_seen = temp;
        // At this point the new profile is complete and synced beside the target...
        EXPECT_EQ(fs::path(temp).parent_path(), dir.path());
        EXPECT_EQ(loadProfile(temp).name, "new");
        // ...and the target still holds the old one.
        EXPECT_EQ(readFile(path), old_bytes);
        throw Error("simulated crash");
    });
    EXPECT_THROW(saveProfile(new_profile, path), Error);
    setProfileSaveHookForTest(nullptr);

    EXPECT_FALSE(temp_seen.empty());
    EXPECT_EQ(readFile(path), old_bytes);
    EXPECT_EQ(loadProfile(path).name, "old");
    EXPECT_EQ(dir.entries(), std::vector<std::string>{"actor.json"});

    saveProfile(new_profile, path);  // and without the crash it is replaced
    EXPECT_EQ(loadProfile(path).name, "new");
    EXPECT_EQ(dir.entries(), std::vector<std::string>{"actor.json"});
}

TEST(ProfileIo, FailedRenameLeavesNoTempFile) {
    TempDir dir;
    fs::create_directory(dir.path() / "actor.json");  // a directory where the file should go
    try {
        saveProfile(testProfile(testLayout()), (dir.path() / "actor.json").string());
        FAIL() << "no error";
    } catch (const Error& e) {
        EXPECT_NE(std::string(e.what()).find("actor.json: cannot rename"), std::string::npos)
            << e.what();
    }
    EXPECT_EQ(dir.entries(), std::vector<std::string>{"actor.json"});
    EXPECT_TRUE(fs::is_directory(dir.path() / "actor.json"));
}

TEST(ProfileIo, SaveIntoMissingDirectoryFails) {
    try {
        saveProfile(testProfile(testLayout()), "/nonexistent-facebox-dir/p.json");
        FAIL() << "no error";
    } catch (const Error& e) {
        EXPECT_NE(std::string(e.what()).find(
                      "/nonexistent-facebox-dir/p.json: cannot create a temporary file in "
                      "/nonexistent-facebox-dir"),
                  std::string::npos)
            << e.what();
    }
}

TEST(ProfileIo, SaveIntoReadOnlyDirectoryKeepsOldProfile) {
    if (::geteuid() == 0) GTEST_SKIP() << "root ignores directory permissions";
    TempDir dir;
    const std::string path = (dir.path() / "actor.json").string();
    saveProfile(testProfile(testLayout()), path);
    const std::string old_bytes = readFile(path);
    ::chmod(dir.path().c_str(), 0555);
    Profile changed = testProfile(testLayout());
    changed.name = "changed";
    EXPECT_THROW(saveProfile(changed, path), Error);
    ::chmod(dir.path().c_str(), 0755);
    EXPECT_EQ(readFile(path), old_bytes);
    EXPECT_EQ(dir.entries(), std::vector<std::string>{"actor.json"});
}

// The eyes' calibration (issue 13 item 3) is saved with the profile and read back exactly;
// a profile without it (older, or a layout without eyes) has none.
TEST(ProfileIo, EyesRoundTripAndAreOptional) {
    Profile p = testProfile(testLayout());
    EyeProfile eye;
    eye.side = EyeSide::Right;
    eye.rest = {{530.25F, 295.5F}, 278.25F, 306.75F, 11.25F, 1.0F, 27};
    eye.steps[0] = {{542.5F, 295.0F}, 279.0F, 306.0F, 10.25F, 0.75F, 17};
    eye.steps[4] = {{530.0F, 298.0F}, 295.5F, 298.5F, 0.0F, 0.0F, 17};
    p.eyes = {eye};
    const std::string text = profileToJson(p);
    const Json j = Json::parse(text);
    EXPECT_EQ(j["eyes"][0]["side"], "right");
    EXPECT_EQ(j["eyes"][0]["steps"].size(), 2U) << "steps not captured are left out";
    EXPECT_TRUE(j["eyes"][0]["steps"].contains("eyes_closed"));
    const Profile back = profileFromJson(text, "P.json");
    ASSERT_EQ(back.eyes.size(), 1U);
    EXPECT_EQ(back.eyes[0].side, EyeSide::Right);
    EXPECT_EQ(back.eyes[0].rest.pupil.x, 530.25F);
    EXPECT_EQ(back.eyes[0].rest.frames, 27);
    EXPECT_EQ(back.eyes[0].steps[0].found, 0.75F);
    EXPECT_EQ(back.eyes[0].steps[4].upper_lid, 295.5F);
    EXPECT_EQ(back.eyes[0].steps[1].frames, 0);
    EXPECT_TRUE(profileFromJson(profileToJson(testProfile(testLayout())), "P.json").eyes.empty());
}

std::string loadError(const std::string& text) {
    try {
        profileFromJson(text, "P.json");
    } catch (const Error& e) {
        return e.what();
    } catch (const std::exception& e) {
        return std::string("(not a facebox::Error: exit 3) ") + e.what();
    }
    return "(no error)";
}

// The valid profile's JSON, changed by `edit`.
std::string edited(const std::function<void(Json&)>& edit) {
    Json j = Json::parse(profileToJson(testProfile(testLayout())));
    edit(j);
    return j.dump();
}

TEST(ProfileIo, BadEyesAreNamed) {
    const Json sample = {{"pupil", {1.0, 2.0}}, {"upper_lid", 1.0}, {"lower_lid", 2.0},
                         {"iris_radius", 3.0}, {"found", 1.0}, {"frames", 5}};
    const auto with = [&](const Json& eyes) {
        return loadError(edited([&](Json& j) { j["eyes"] = eyes; }));
    };
    EXPECT_NE(with(Json::array({{{"side", "up"}, {"rest", sample}, {"steps", Json::object()}}}))
                  .find("P.json: eyes[0].side: \"up\" is not \"left\" or \"right\""),
              std::string::npos);
    EXPECT_NE(with(Json::array({{{"side", "left"}, {"rest", sample},
                                 {"steps", {{"eyes_sideways", sample}}}}}))
                  .find("P.json: eyes[0].steps: \"eyes_sideways\" is not an eye step"),
              std::string::npos);
    Json bad = sample;
    bad["found"] = 2.0;
    EXPECT_NE(with(Json::array({{{"side", "left"}, {"rest", bad}, {"steps", Json::object()}}}))
                  .find("P.json: eyes[0].rest.found: must be between 0 and 1, got 2"),
              std::string::npos)
        << with(Json::array({{{"side", "left"}, {"rest", bad}, {"steps", Json::object()}}}));
}

TEST(ProfileIoErrors, LoadErrorsNameFileAndField) {
    const std::pair<std::string, std::string> cases[] = {
        {"{\"format\": ", "P.json: not valid JSON: parse error"},
        {"[1, 2]", "P.json: not a facebox profile"},
        {"{\"name\": \"x\"}", "P.json: not a facebox profile"},
        {edited([](Json& j) { j["format"] = "other"; }), "P.json: not a facebox profile"},
        {edited([](Json& j) { j["version"] = 2; }), "P.json: profile version 2 is not supported"},
        {edited([](Json& j) { j.erase("version"); }), "P.json: missing field \"version\""},
        {edited([](Json& j) { j.erase("rest"); }), "P.json: missing field \"rest\""},
        {edited([](Json& j) { j.erase("layout_fingerprint"); }),
         "P.json: missing field \"layout_fingerprint\""},
        {edited([](Json& j) { j["name"] = 5; }), "P.json: name: expected a string, got number"},
        {edited([](Json& j) { j["markers"][1] = 5; }),
         "P.json: markers[1]: expected a string, got number"},
        {edited([](Json& j) { j["markers"][1] = "brow_l"; }),
         "P.json: markers: \"brow_l\" is listed twice"},
        {edited([](Json& j) { j["rest"].erase(2); }),
         "P.json: rest has 2 positions, expected 3 (one per marker)"},
        {edited([](Json& j) { j["rest"][0] = Json({1.0}); }),
         "P.json: rest[0]: expected [x, y] numbers, got array"},
        {edited([](Json& j) { j["rest"][0][1] = "y"; }),
         "P.json: rest[0]: expected [x, y] numbers"},
        {edited([](Json& j) { j["poses"].erase("jaw_open"); }),
         "P.json: poses: no pose for group \"jaw_open\""},
        {edited([](Json& j) { j["poses"]["extra"] = j["rest"]; }),
         "P.json: poses: \"extra\" is not in \"groups\""},
        {edited([](Json& j) { j["poses"]["brows_up"].erase(0); }),
         "P.json: poses.brows_up has 2 positions, expected 3"},
        {edited([](Json& j) { j.erase("quality"); }), "P.json: missing field \"quality\""},
        {edited([](Json& j) { j["quality"].erase("pairs"); }),
         "P.json: missing field \"quality.pairs\""},
        {edited([](Json& j) { j["quality"]["regions"][0]["condition"] = "big"; }),
         "P.json: quality.regions[0].condition: expected a number, got string"},
        {edited([](Json& j) { j["quality"]["pairs"][1].erase("cosine"); }),
         "P.json: missing field \"quality.pairs[1].cosine\""},
    };
    for (const auto& [text, expected] : cases) {
        const std::string message = loadError(text);
        EXPECT_EQ(message.rfind(expected, 0), 0U)
            << "message:  " << message << "\nexpected: " << expected;
    }
}

// Numbers a double cannot hold, or an int, or a frame: a `file: key` error, never exit 3.
TEST(ProfileIoErrors, NumbersOutOfRangeNameTheField) {
    std::string valid = profileToJson(testProfile(testLayout()));
    const auto replaceFirstRest = [&](const std::string& number) {
        Json j = Json::parse(valid);
        std::string text = j.dump();
        const std::string rest = "\"rest\":[[";
        const auto at = text.find(rest) + rest.size();
        const auto comma = text.find(',', at);
        return text.substr(0, at) + number + text.substr(comma);
    };
    const std::pair<std::string, std::string> cases[] = {
        {replaceFirstRest("1e400"), "P.json: rest[0][0]: number out of range"},
        {replaceFirstRest(std::string(400, '9')), "P.json: rest[0][0]: number out of range"},
        {replaceFirstRest("2147483647"), "P.json: rest[0]: [2.14748e+09, 100.5] is not a position"},
        {replaceFirstRest("-1"), "P.json: rest[0]: [-1, 100.5] is not a position"},
        {replaceFirstRest("1e300"), "P.json: rest[0]: [1e+300, 100.5] is not a position"},
        {edited([](Json& j) { j["quality"]["regions"][0]["markers"] = 4294967297LL; }),
         "P.json: quality.regions[0].markers: must be between 0 and"},
        {edited([](Json& j) { j["quality"]["regions"][0]["sigma_min"] = -1.0; }),
         "P.json: quality.regions[0].sigma_min: must be between 0 and"},
        {edited([](Json& j) { j["quality"]["pairs"][0]["cosine"] = 7.0; }),
         "P.json: quality.pairs[0].cosine: must be between"},
    };
    for (const auto& [text, expected] : cases) {
        const std::string message = loadError(text);
        EXPECT_EQ(message.rfind(expected, 0), 0U)
            << "message:  " << message << "\nexpected: " << expected;
    }
}

TEST(ProfileIoErrors, NamesAreLimitedAndHaveNoControlCharacters) {
    const std::pair<std::string, std::string> cases[] = {
        {edited([](Json& j) { j["markers"][1] = "bad\nname"; }),
         "P.json: markers[1]: \"bad\\nname\" contains a control character"},
        {edited([](Json& j) { j["name"] = "x\x1b[2J"; }),
         "P.json: name: \"x\\x1b[2J\" contains a control character"},
        {edited([](Json& j) { j["groups"][0] = std::string(65, 'g'); }),
         "P.json: groups[0]: \"gggg"},
        {edited([](Json& j) {
             j["markers"] = Json::array();
             for (int i = 0; i < 1025; ++i) j["markers"].push_back("m" + std::to_string(i));
         }),
         "P.json: markers: 1025 names, at most 1024 allowed"},
    };
    for (const auto& [text, expected] : cases) {
        const std::string message = loadError(text);
        EXPECT_EQ(message.rfind(expected, 0), 0U)
            << "message:  " << message << "\nexpected: " << expected;
        EXPECT_EQ(message.find('\n'), std::string::npos) << message;
    }
}

// 100k marker names used to take 30 s (a quadratic duplicate check) before being refused.
TEST(ProfileIoErrors, HugeNameListIsRefusedQuickly) {
    Json j = Json::parse(profileToJson(testProfile(testLayout())));
    j["markers"] = Json::array();
    for (int i = 0; i < 100000; ++i) j["markers"].push_back("m" + std::to_string(i));
    const std::string text = j.dump();
    const auto start = std::chrono::steady_clock::now();
    EXPECT_EQ(loadError(text).rfind("P.json: markers: 100000 names", 0), 0U);
    EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(2));
}

TEST(ProfileMatch, PositionsOutsideTheCameraFrameAreRefused) {
    const Layout layout = testLayout();
    Profile p = testProfile(layout);
    EXPECT_NO_THROW(checkProfileMatches(p, layout, "P.json", 1280, 720));
    p.rest[2] = {150.0F, 900.0F};
    try {
        checkProfileMatches(p, layout, "P.json", 1280, 720);
        FAIL() << "no error";
    } catch (const Error& e) {
        EXPECT_EQ(std::string(e.what()),
                  "P.json: rest[2] (marker \"jaw\") at [150, 900] is outside the 1280x720 "
                  "camera frame");
    }
    EXPECT_NO_THROW(checkProfileMatches(p, layout, "P.json"));  // frame size unknown
}

TEST(ProfileMatch, TheLensItWasMadeThroughIsRecordedAndChecked) {
    const Layout layout = testLayout();
    Profile p = testProfile(layout);
    p.lens = "pinhole fx=900 fy=900 cx=640 cy=360 k1=-0.25 k2=0.08 p1=0.001 p2=-0.001 k3=0";
    const Profile back = profileFromJson(profileToJson(p), "P.json");
    EXPECT_EQ(back.lens, p.lens);
    EXPECT_NO_THROW(checkProfileLens(back, p.lens, "P.json"));
    EXPECT_NO_THROW(checkProfileLens(back, "", "P.json")) << "the config's lens not known";
    try {
        checkProfileLens(back, "none", "P.json");
        FAIL() << "no error";
    } catch (const Error& e) {
        EXPECT_EQ(std::string(e.what()),
                  "P.json: calibrated through another lens correction than the config's "
                  "([camera.lens] \"" + p.lens + "\", the config has none); recalibrate, or use "
                  "the [camera.lens] the profile was made with");
    }
    // Older profiles carry no record: not checked, and not written back with one.
    p.lens.clear();
    const Profile older = profileFromJson(profileToJson(p), "P.json");
    EXPECT_TRUE(older.lens.empty());
    EXPECT_NO_THROW(checkProfileLens(older, "none", "P.json"));
    EXPECT_EQ(profileToJson(p).find("\"lens\""), std::string::npos);
    // A damaged record is an error with the file's name.
    auto j = nlohmann::json::parse(profileToJson(p));
    j["lens"] = std::string("pinhole\x01");
    EXPECT_THROW(profileFromJson(j.dump(), "P.json"), Error);
    j["lens"] = 5;
    EXPECT_THROW(profileFromJson(j.dump(), "P.json"), Error);
}

TEST(ProfileIoErrors, MissingFile) {
    try {
        loadProfile("/nonexistent/P.json");
        FAIL() << "no error";
    } catch (const Error& e) {
        EXPECT_EQ(std::string(e.what()),
                  "/nonexistent/P.json: cannot read: No such file or directory");
    }
}

std::string mismatch(const Profile& profile, const std::string& toml) {
    try {
        checkProfileMatches(profile, testLayout(toml), "P.json");
    } catch (const Error& e) {
        return e.what();
    }
    return "(no error)";
}

TEST(ProfileMatch, SameLayoutMatches) {
    const Layout layout = testLayout();
    EXPECT_NO_THROW(checkProfileMatches(testProfile(layout), layout, "P.json"));
    // Positions and windows may be tuned after calibrating.
    std::string moved = kLayoutToml;
    moved.replace(moved.find("at = [100, 100]"), 15, "at = [110, 90]\nwindow = [40, 40]");
    EXPECT_NO_THROW(checkProfileMatches(testProfile(layout), testLayout(moved), "P.json"));
}

TEST(ProfileMatch, ListsMissingAndExtraNames) {
    const Profile profile = testProfile(testLayout());
    std::string toml = kLayoutToml;
    toml.replace(toml.find("name = \"brow_r\""), 15, "name = \"brow_r2\"");
    toml +=
        "[[marker]]\nname = \"chin\"\ncolor = \"blue\"\nat = [150, 350]\nregion = \"lower\"\n"
        "[[group]]\nname = \"smile\"\nregion = \"lower\"\n"
        "[[blendshape]]\nname = \"mouthSmileLeft\"\ngroup = \"smile\"\n";
    const std::string message = mismatch(profile, toml);
    EXPECT_EQ(message.rfind("P.json: made for a different layout than the config (", 0), 0U)
        << message;
    EXPECT_NE(message.find("markers missing from the profile: \"brow_r2\", \"chin\""),
              std::string::npos)
        << message;
    EXPECT_NE(message.find("markers not in the config: \"brow_r\";"), std::string::npos) << message;
    EXPECT_NE(message.find("groups missing from the profile: \"smile\")"), std::string::npos)
        << message;
    EXPECT_NE(message.find("recalibrate"), std::string::npos) << message;
}

TEST(ProfileMatch, SameNamesDifferentInfluence) {
    std::string toml = kLayoutToml;
    toml +=
        "[[blendshape]]\nname = \"browOuterUpLeft\"\ngroup = \"brows_up\"\ninfluence = { brow_l = "
        "1.0 }\n";
    const std::string message = mismatch(testProfile(testLayout()), toml);
    EXPECT_NE(
        message.find("same markers and groups, but regions, blendshapes or influences differ"),
        std::string::npos)
        << message;
}

TEST(ProfileMatch, OrderMatters) {
    Profile profile = testProfile(testLayout());
    std::swap(profile.markers[0], profile.markers[1]);
    const std::string message = mismatch(profile, kLayoutToml);
    EXPECT_NE(message.find("markers in a different order"), std::string::npos) << message;
}

}  // namespace
}  // namespace facebox
