// Profile directory of the box (see profile_store.hpp).
#include "firmware-app/storage/profile_store.hpp"

#include <algorithm>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <system_error>

#include "firmware-app/storage/profile_io.hpp"
#include "pipeline/error.hpp"

namespace facebox {
namespace fs = std::filesystem;

namespace {

constexpr const char* kActiveFile = "active";

bool validName(const std::string& name) {
    if (name.empty() || name.size() > 100 || name == "." || name == "..") return false;
    return std::all_of(name.begin(), name.end(), [](char c) {
        return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
               c == '-' || c == '_' || c == '.';
    });
}

}  // namespace

std::string ProfileStore::timeName() {
    const std::time_t t = std::time(nullptr);
    std::tm tm{};
    gmtime_r(&t, &tm);
    char buf[32];
    std::strftime(buf, sizeof buf, "live-%Y%m%d-%H%M%S", &tm);
    return buf;
}

std::string ProfileStore::saveAndActivate(Profile& profile) {
    std::error_code ec;
    fs::create_directories(dir_, ec);
    if (ec) throw Error("profile_dir " + dir_ + ": cannot create: " + ec.message());
    std::string base = profile.name.empty() ? timeName() : profile.name;
    if (!validName(base)) base = timeName();
    std::string name = base;
    for (int n = 2; fs::exists(fs::path(dir_) / (name + ".json")); ++n) {
        name = base + "-" + std::to_string(n);
    }
    profile.name = name;
    const std::string path = (fs::path(dir_) / (name + ".json")).string();
    saveProfile(profile, path);
    writeFileAtomically((fs::path(dir_) / kActiveFile).string(), name + ".json\n");
    return path;
}

void ProfileStore::activate(const std::string& name) {
    const std::string stem =
        name.size() > 5 && name.ends_with(".json") ? name.substr(0, name.size() - 5) : name;
    if (!validName(stem) || !fs::is_regular_file(fs::path(dir_) / (stem + ".json"))) {
        throw Error("no profile '" + name + "' in " + dir_);
    }
    writeFileAtomically((fs::path(dir_) / kActiveFile).string(), stem + ".json\n");
}

std::optional<std::string> ProfileStore::activePath() const {
    std::ifstream in(fs::path(dir_) / kActiveFile);
    std::string file;
    if (!in || !std::getline(in, file)) return std::nullopt;
    while (!file.empty() && (file.back() == '\r' || file.back() == ' ')) file.pop_back();
    if (file.empty() || file.find('/') != std::string::npos) return std::nullopt;
    const fs::path path = fs::path(dir_) / file;
    if (!fs::is_regular_file(path)) return std::nullopt;
    return path.string();
}

std::vector<ProfileEntry> ProfileStore::list() const {
    std::vector<ProfileEntry> out;
    std::error_code ec;
    if (!fs::is_directory(dir_, ec)) return out;
    const std::optional<std::string> active = activePath();
    for (const auto& entry : fs::directory_iterator(dir_, ec)) {
        if (!entry.is_regular_file() || entry.path().extension() != ".json") continue;
        ProfileEntry e;
        e.name = entry.path().stem().string();
        e.path = entry.path().string();
        e.active = active && *active == e.path;
        try {
            e.created_utc = loadProfile(e.path).created_utc;
        } catch (const Error&) {
            // listed, but without a date: activating it will report why it is unusable
        }
        out.push_back(std::move(e));
    }
    std::sort(out.begin(), out.end(), [](const ProfileEntry& a, const ProfileEntry& b) {
        return a.created_utc != b.created_utc ? a.created_utc > b.created_utc : a.name > b.name;
    });
    return out;
}

std::optional<Profile> loadUsableProfile(const std::string& path, const Layout& layout,
                                         std::string& warning, int frame_width,
                                         int frame_height, const std::string& lens) {
    try {
        Profile p = loadProfile(path);
        checkProfileMatches(p, layout, path, frame_width, frame_height);
        checkProfileLens(p, lens, path);
        return p;
    } catch (const Error& e) {
        warning = e.what();
        return std::nullopt;
    }
}

}  // namespace facebox
