// web/ embedded into the binary (web/embed.cmake, web/web_assets.hpp): every asset file is
// there byte for byte with the right content type, "/" is the page, and nothing else resolves.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>

#include "web/web_assets.hpp"

namespace fs = std::filesystem;
using facebox::web::allAssets;
using facebox::web::findAsset;

namespace {

const fs::path kWebDir = fs::path(FACEBOX_SOURCE_DIR) / "web";

// The same list as FACEBOX_WEB_NOT_ASSETS in web/CMakeLists.txt.
const std::set<std::string> kNotAssets = {"CMakeLists.txt", "embed.cmake", "README.md",
                                          "web_assets.hpp", "web_assets.cpp"};

std::string readFile(const fs::path& path) {
    std::ifstream in(path, std::ios::binary);
    std::ostringstream out;
    out << in.rdbuf();
    return out.str();
}

}  // namespace

TEST(WebAssets, EveryFileInWebIsEmbeddedByteForByte) {
    std::size_t files = 0;
    for (const fs::directory_entry& entry : fs::directory_iterator(kWebDir)) {
        const std::string name = entry.path().filename().string();
        if (!entry.is_regular_file() || kNotAssets.count(name) != 0) continue;
        ++files;
        const auto* asset = findAsset("/" + name);
        ASSERT_NE(asset, nullptr) << "web/" << name << " is not embedded";
        EXPECT_EQ(asset->path, "/" + name);
        const std::string bytes = readFile(entry.path());
        EXPECT_EQ(asset->body.size(), bytes.size()) << name;
        EXPECT_TRUE(asset->body == bytes) << "web/" << name << " differs from its embedded copy";
    }
    EXPECT_EQ(allAssets().size(), files) << "an embedded asset has no file in web/";
    for (const std::string name : {"index.html", "style.css", "app.js"}) {
        EXPECT_NE(findAsset("/" + name), nullptr) << name;
    }
}

TEST(WebAssets, ContentTypes) {
    EXPECT_EQ(findAsset("/index.html")->content_type, "text/html; charset=utf-8");
    EXPECT_EQ(findAsset("/style.css")->content_type, "text/css; charset=utf-8");
    EXPECT_EQ(findAsset("/app.js")->content_type, "text/javascript; charset=utf-8");
    for (const auto& asset : allAssets()) {
        EXPECT_FALSE(asset.content_type.empty()) << asset.path;
    }
}

TEST(WebAssets, RootIsTheIndexAndQueriesAreIgnored) {
    const auto* index = findAsset("/index.html");
    ASSERT_NE(index, nullptr);
    EXPECT_EQ(findAsset("/"), index);
    EXPECT_EQ(findAsset("/?token=x"), index);
    EXPECT_EQ(findAsset("/app.js?v=2"), findAsset("/app.js"));
    EXPECT_NE(index->body.find("<!doctype html>"), std::string_view::npos);
}

TEST(WebAssets, UnknownPathsAndTraversalGiveNothing) {
    for (const char* path :
         {"", "index.html", "/nope.html", "/../CMakeLists.txt", "/%2e%2e/", "/%2e%2e/CMakeLists.txt",
          "//etc/passwd", "/./index.html", "//index.html", "/index.html/", "/INDEX.HTML",
          "/CMakeLists.txt", "/embed.cmake", "/README.md", "/web_assets.hpp", "/api/status",
          "/preview.mjpeg"}) {
        EXPECT_EQ(findAsset(path), nullptr) << '"' << path << '"';
    }
    EXPECT_EQ(findAsset(std::string_view("/index.html\0x", 13)), nullptr);
}
