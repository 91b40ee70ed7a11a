// The active calibration profile as the box reports it: the profile the solver uses (the
// pipeline thread installs it), its name, file, quality warnings and the last failure to load
// or save one (the control thread saves). One mutex; every method thread-safe.
#pragma once

#include <memory>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include "pipeline/profile.hpp"

namespace facebox {

struct ProfileInfo {
    std::shared_ptr<const Profile> profile;
    std::string name;  // "" when uncalibrated
    std::string path;  // "" until saved
    std::vector<std::string> warnings;
    std::string error;
};

class ProfileBoard {
  public:
    [[nodiscard]] ProfileInfo get() const {
        std::lock_guard lock(mutex_);
        return info_;
    }
    [[nodiscard]] std::shared_ptr<const Profile> profile() const {
        std::lock_guard lock(mutex_);
        return info_.profile;
    }
    // A profile became active (loaded, activated, or just calibrated and not saved yet).
    void setActive(std::shared_ptr<const Profile> profile, std::string path) {
        std::lock_guard lock(mutex_);
        info_.name = profile ? profile->name : "";
        info_.warnings = profile ? profile->quality.warnings : std::vector<std::string>{};
        info_.profile = std::move(profile);
        info_.path = std::move(path);
    }
    // The active profile was saved under `name` (a clash gets a suffix) at `path`, or could
    // not be (`error`).
    void setSaved(std::string name, std::string path, std::string error) {
        std::lock_guard lock(mutex_);
        info_.name = std::move(name);
        info_.path = std::move(path);
        info_.error = std::move(error);
    }
    void setError(std::string error) {
        std::lock_guard lock(mutex_);
        info_.error = std::move(error);
    }

  private:
    mutable std::mutex mutex_;
    ProfileInfo info_;
};

}  // namespace facebox
