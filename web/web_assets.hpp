// The status page's files (web/*.html, .css, .js, ...), embedded into the binary at build
// time by web/embed.cmake: the HTTP server serves these and nothing from the file system.
#pragma once

#include <cstddef>
#include <span>
#include <string_view>

namespace facebox::web {

struct Asset {
    std::string_view path;          // "/index.html"
    std::string_view content_type;  // "text/html; charset=utf-8"
    std::string_view body;          // the file's bytes, unchanged
};

// The asset served at a request path: "/" is /index.html and a query string ("?t=1") is
// ignored. Any other path is matched exactly against the embedded names, so "..", "%2e" or
// "//" can never reach anything else; nullptr if there is no such asset.
const Asset* findAsset(std::string_view path);

// Every embedded asset, in file-name order.
std::span<const Asset> allAssets();

}  // namespace facebox::web
