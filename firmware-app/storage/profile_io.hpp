// Calibration profiles on disk (SPEC section 4): JSON, format "facebox-profile" version 1
// (documented in docs/CONFIG.md), saved atomically so a crash or power cut leaves either the
// old profile or the new one, never a torn file. Errors are facebox::Error naming the file.
#pragma once

#include <functional>
#include <string>

#include "pipeline/layout.hpp"
#include "pipeline/profile.hpp"

namespace facebox {

// Writes `profile` to `path`: a temp file in the same directory, fsync, rename over `path`,
// fsync of the directory. An empty created_utc is written as the current time. Throws
// facebox::Error (the previous file at `path`, if any, is then untouched).
void saveProfile(const Profile& profile, const std::string& path);

// Reads and checks a profile: format, version, every field, sizes consistent with its own
// marker and group lists. Throws facebox::Error, e.g. "P.json: not a facebox profile".
Profile loadProfile(const std::string& path);

// Throws facebox::Error unless `profile` was made for `layout` (same layoutFingerprint and
// marker/group lists); the message lists markers and groups missing or extra. With a frame
// size (the configured camera's), every rest and pose position must lie inside it too.
void checkProfileMatches(const Profile& profile, const Layout& layout, const std::string& path,
                         int frame_width = 0, int frame_height = 0);
// A profile records the lens correction it was calibrated through (Profile::lens); `lens` is
// the config's (lensFingerprint). Throws if both are known and differ.
void checkProfileLens(const Profile& profile, const std::string& lens, const std::string& path);

// The JSON text saveProfile writes, and its parser (`name` stands for the file in messages).
std::string profileToJson(const Profile& profile);
Profile profileFromJson(const std::string& text, const std::string& name);

// Replaces `path` with `data` atomically: temp file in the same directory, fsync, rename,
// fsync of the directory (also used for take sidecars). Throws facebox::Error.
void writeFileAtomically(const std::string& path, const std::string& data);

// Removes the temporary files writeFileAtomically leaves when a power cut or a crash stops it
// before its rename (".NAME.tmp-XXXXXX" in `dir`). They hold nothing the box still needs: the
// file they were for is either the old one or the new one, whole. Returns how many went.
int removeStaleTempFiles(const std::string& dir);

// Test seam: called with the temp file's path after it is written and synced, just before
// the rename. Throwing from it simulates a crash at the worst moment. Empty: no hook.
void setProfileSaveHookForTest(std::function<void(const std::string& temp_path)> hook);

}  // namespace facebox
