// The box's calibration profiles in `calibration.profile_dir` (SPEC section 4, issue 3):
//   <dir>/<name>.json   one profile per live calibration ("live-20261213-141502"), written
//                       atomically by saveProfile (temp file, fsync, rename, fsync of the dir)
//   <dir>/active        the file name of the active profile, one line, also replaced atomically
// A new calibration never overwrites an older profile, so a bad one is undone by activating
// the previous one (HTTP, issue 4). At start the daemon loads the active profile; a missing,
// unreadable or mismatched one is a warning and the daemon runs uncalibrated.
// Used from the daemon's control thread only (file I/O never runs on the pipeline thread).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "pipeline/layout.hpp"
#include "pipeline/profile.hpp"

namespace facebox {

struct ProfileEntry {
    std::string name;  // file stem
    std::string path;
    std::string created_utc;
    bool active = false;
};

class ProfileStore {
  public:
    explicit ProfileStore(std::string dir) : dir_(std::move(dir)) {}

    // Saves `profile` as <dir>/<profile.name>.json (a name is made from the time when empty,
    // and a clash gets a -2, -3 suffix) and makes it active. Creates the directory. Returns
    // the path. Throws facebox::Error; the previous active profile then stays active.
    std::string saveAndActivate(Profile& profile);
    // Makes an existing profile active. Throws facebox::Error if there is none by that name.
    void activate(const std::string& name);
    // Path of the active profile, if `active` names a file that exists.
    [[nodiscard]] std::optional<std::string> activePath() const;
    // Every profile, newest first. Unreadable files are listed with an empty created_utc.
    [[nodiscard]] std::vector<ProfileEntry> list() const;
    [[nodiscard]] const std::string& dir() const { return dir_; }

    // A profile name made from the UTC time: "live-20261213-141502".
    static std::string timeName();

  private:
    std::string dir_;
};

// Loads the profile at `path` and checks it against `layout` (and `lens`, the config's
// lensFingerprint, when given); nullopt and `warning` set when it cannot be used (the daemon
// then runs uncalibrated).
std::optional<Profile> loadUsableProfile(const std::string& path, const Layout& layout,
                                         std::string& warning, int frame_width = 0,
                                         int frame_height = 0, const std::string& lens = "");

}  // namespace facebox
