// Lookup over the table web/embed.cmake generates (web_assets_data.cpp in the build tree).
#include "web/web_assets.hpp"

namespace facebox::web {
namespace detail {
extern const Asset kAssets[];
extern const std::size_t kAssetCount;
}  // namespace detail

std::span<const Asset> allAssets() { return {detail::kAssets, detail::kAssetCount}; }

const Asset* findAsset(std::string_view path) {
    path = path.substr(0, path.find('?'));
    if (path == "/") path = "/index.html";
    for (const Asset& asset : allAssets()) {
        if (asset.path == path) return &asset;
    }
    return nullptr;
}

}  // namespace facebox::web
