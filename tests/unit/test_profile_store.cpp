// The box's profile directory (firmware-app/storage/profile_store.hpp).
#include "firmware-app/storage/profile_store.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "../support/run_command.hpp"
#include "firmware-app/config/default_config.hpp"
#include "firmware-app/storage/profile_io.hpp"
#include "pipeline/calibration.hpp"
#include "pipeline/error.hpp"

namespace facebox {
namespace {

using testing::TempDir;

Profile someProfile(const Layout& layout, float shift) {
    std::vector<Vec2> rest;
    for (const MarkerDef& m : layout.markers) rest.push_back(m.at);
    std::vector<std::vector<Vec2>> poses(layout.groups.size(), rest);
    for (std::size_t g = 0; g < poses.size(); ++g) {
        for (std::size_t m = 0; m < rest.size(); ++m) {
            if (layout.markers[m].region == layout.groups[g].region) {
                poses[g][m].y += shift + static_cast<float>(g % 3) + static_cast<float>(m % 5);
                poses[g][m].x += static_cast<float>((g * 7 + m) % 4);
            }
        }
    }
    return makeProfile(layout, rest, poses);
}

TEST(ProfileStore, SavesActivatesAndNeverOverwritesAnOlderProfile) {
    TempDir dir("store");
    const Config config = defaultConfig();
    ProfileStore store((dir.path() / "profiles").string());
    EXPECT_FALSE(store.activePath()) << "nothing yet";
    EXPECT_TRUE(store.list().empty());

    Profile a = someProfile(config.layout, 4.0F);
    a.name = "actor";
    const std::string pa = store.saveAndActivate(a);
    EXPECT_EQ(std::filesystem::path(pa).filename(), "actor.json");
    ASSERT_TRUE(store.activePath());
    EXPECT_EQ(*store.activePath(), pa);

    Profile b = someProfile(config.layout, 6.0F);
    b.name = "actor";  // same name: kept apart, not overwritten
    const std::string pb = store.saveAndActivate(b);
    EXPECT_EQ(b.name, "actor-2");
    EXPECT_EQ(*store.activePath(), pb);
    EXPECT_EQ(loadProfile(pa).rest.size(), config.layout.markers.size());

    store.activate("actor");
    EXPECT_EQ(*store.activePath(), pa);
    const auto list = store.list();
    ASSERT_EQ(list.size(), 2U);
    int active = 0;
    for (const ProfileEntry& e : list) active += e.active ? 1 : 0;
    EXPECT_EQ(active, 1);
    EXPECT_THROW(store.activate("nobody"), Error);
    EXPECT_THROW(store.activate("../etc/passwd"), Error);
    EXPECT_EQ(*store.activePath(), pa) << "a failed activation changes nothing";
}

TEST(ProfileStore, UnnamedProfilesGetATimeName) {
    TempDir dir("store_unnamed");
    const Config config = defaultConfig();
    ProfileStore store(dir.path().string());
    Profile p = someProfile(config.layout, 5.0F);
    p.name.clear();
    store.saveAndActivate(p);
    EXPECT_EQ(p.name.rfind("live-", 0), 0U) << p.name;
}

TEST(ProfileStore, ACrashWhileSavingLeavesTheActiveProfileIntact) {
    TempDir dir("store_crash");
    const Config config = defaultConfig();
    ProfileStore store(dir.path().string());
    Profile a = someProfile(config.layout, 4.0F);
    a.name = "good";
    const std::string pa = store.saveAndActivate(a);
    // The "crash": the hook throws after the temp file is written, before the rename.
    setProfileSaveHookForTest([](const std::string&) { throw Error("simulated power cut"); });
    Profile b = someProfile(config.layout, 9.0F);
    b.name = "good";
    EXPECT_THROW(store.saveAndActivate(b), Error);
    setProfileSaveHookForTest({});
    ASSERT_TRUE(store.activePath());
    EXPECT_EQ(*store.activePath(), pa);
    std::string warning;
    const auto loaded = loadUsableProfile(*store.activePath(), config.layout, warning);
    ASSERT_TRUE(loaded) << warning;
    ASSERT_EQ(loaded->poses.size(), a.poses.size());
    for (std::size_t m = 0; m < a.rest.size(); ++m) {
        EXPECT_FLOAT_EQ(loaded->poses[0][m].y, a.poses[0][m].y) << "the old profile, not the new";
    }
}

TEST(ProfileStore, AMismatchedOrBrokenActiveProfileIsAWarning) {
    TempDir dir("store_bad");
    const Config config = defaultConfig();
    {
        std::ofstream(dir / "broken.json") << "{ not json";
        std::ofstream(dir / "active") << "broken.json\n";
    }
    ProfileStore store(dir.path().string());
    ASSERT_TRUE(store.activePath());
    std::string warning;
    EXPECT_FALSE(loadUsableProfile(*store.activePath(), config.layout, warning));
    EXPECT_NE(warning.find("broken.json"), std::string::npos) << warning;
    std::ofstream(dir / "active") << "../../etc/passwd\n";
    EXPECT_FALSE(store.activePath()) << "the pointer never leaves the directory";
    // Made through another [camera.lens] than the config's: a warning, not used.
    Profile lensed = someProfile(config.layout, 4.0F);
    lensed.name = "lensed";
    lensed.lens = "pinhole fx=900 fy=900 cx=640 cy=360 k1=-0.2 k2=0 p1=0 p2=0 k3=0";
    const std::string path = store.saveAndActivate(lensed);
    EXPECT_TRUE(loadUsableProfile(path, config.layout, warning, 0, 0, lensed.lens)) << warning;
    EXPECT_FALSE(loadUsableProfile(path, config.layout, warning, 0, 0, "none"));
    EXPECT_NE(warning.find("another lens correction"), std::string::npos) << warning;
}

}  // namespace
}  // namespace facebox

namespace facebox {
namespace {

// A save cut off before its rename leaves ".NAME.tmp-XXXXXX" behind; the next start clears
// those, and only those.
TEST(ProfileStore, StaleTempFilesOfAnInterruptedSaveAreRemoved) {
    testing::TempDir dir("store_stale_tmp");
    const std::string d = dir.path().string();
    std::ofstream(d + "/.live-20261217-101010.json.tmp-a1B2c3") << "{";
    std::ofstream(d + "/.active.tmp-XyZ123") << "live";
    std::ofstream(d + "/live-20261217-101010.json") << "{}";
    std::ofstream(d + "/.hidden") << "keep";
    std::ofstream(d + "/notes.tmp-abcdef") << "keep";  // not one of ours: no leading dot
    EXPECT_EQ(removeStaleTempFiles(d), 2);
    EXPECT_FALSE(std::filesystem::exists(d + "/.active.tmp-XyZ123"));
    EXPECT_TRUE(std::filesystem::exists(d + "/live-20261217-101010.json"));
    EXPECT_TRUE(std::filesystem::exists(d + "/.hidden"));
    EXPECT_TRUE(std::filesystem::exists(d + "/notes.tmp-abcdef"));
    EXPECT_EQ(removeStaleTempFiles(d + "/missing"), 0);
}

}  // namespace
}  // namespace facebox
