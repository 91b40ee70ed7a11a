// Takes (SPEC section 2 CSV formats, issue 3): a recording in `recording.dir/<id>/` of
//   weights.csv   frame,time_s,<blendshape>...,timecode
//   markers.csv   frame,time_s,<marker>_x,<marker>_y,...,timecode
//   <Slate>_<Take>_<Subject>.csv   the Live Link Face CSV Unreal imports (storage/livelink_csv)
//   take.json     sidecar: name, profile, config hash, wall-clock and monotonic start, fps,
//                 camera, state ("recording" | "complete" | "recovered" | "failed"), frames,
//                 duration, and for a failed take the error.
// The header lines are written and synced when the take starts; rows are written as frames
// arrive; sync() (fflush + fdatasync) is due 0.25 s after the previous one began, so a crash or
// a power cut loses at most the last half second (0.25 s + one frame + one sync's duration).
// A take cut off by a crash still says "recording" in its sidecar: recoverTakes() at the next
// start cuts each CSV back to its last complete line, counts the frames, reads the duration
// from the last row and marks it "recovered" (valid up to there).
// A write that fails (a full or read-only disk) never escapes as an exception from the take
// thread: the daemon calls fail(), which keeps what is on the disk (cut to whole rows) and marks
// the take "failed" with the reason. The sidecar is always rewritten atomically (temp file,
// fsync, rename, fsync of the dir).
//
// Threading: a TakeWriter is used by one thread, the daemon's take-writer thread (file I/O
// and fdatasync must never stall the pipeline).
#pragma once

#include <chrono>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "firmware-app/storage/csv.hpp"
#include "firmware-app/storage/livelink_csv.hpp"
#include "pipeline/layout.hpp"
#include "pipeline/pipeline.hpp"

namespace facebox {

struct TakeMeta {
    std::string name;          // operator's name for the take (may be empty)
    std::string profile;       // active profile name
    std::string config_hash;   // fingerprint of the config the take was made with
    std::string camera;        // camera description
    double fps = 0.0;
    // The stage (issue 14, docs/STAGE.md): the take's slate, number and subject (the box
    // name) name its Live Link Face CSV, <Slate>_<Take>_<Subject>.csv, when livelink_csv.
    std::string slate = "facebox";
    int take_number = 1;
    std::string subject = "facebox";
    bool livelink_csv = true;
};

struct TakeInfo {
    std::string id;            // directory name under recording.dir
    std::string path;          // full directory path
    std::string name;
    std::string state;         // "recording" | "complete" | "recovered" | "failed"
    std::string started_utc;
    std::int64_t frames = 0;
    double duration_s = 0.0;
    std::string error;         // why a "failed" take stopped
    std::string slate;
    int take_number = 0;
    std::string subject;
    std::string livelink_csv;  // its file name in the take directory ("" without one)
    std::string video;         // the reference video's file name ("" without one)
    std::string timecode_start;  // the first row's timecode, hh:mm:ss:ff ("" before one)
    std::int64_t video_frames = 0, video_dropped = 0;
};

class TakeWriter {
public:
    // Creates `root/<id>/` (id = UTC time + sanitised name) and its files. Throws
    // facebox::Error if the directory cannot be made or written.
    TakeWriter(const std::string& root, const Layout& layout, const TakeMeta& meta);
    ~TakeWriter();
    TakeWriter(const TakeWriter&) = delete;
    TakeWriter& operator=(const TakeWriter&) = delete;

    void add(const FrameResult& frame);
    // True when the last sync began 0.25 s ago or more.
    [[nodiscard]] bool syncDue() const;
    void sync();
    // Final sync, sidecar marked "complete". Idempotent.
    void close();
    // After a write or sync failed: closes the files without throwing, cuts both CSVs back to
    // the rows they both hold completely, marks the sidecar "failed" with `reason` (if the
    // sidecar cannot be written either, it still says "recording" and the next start recovers
    // the take). Idempotent; a closed take stays as it is.
    void fail(const std::string& reason);
    // The take's reference video: its file name in the take directory and its counts, for the
    // sidecar (written by close() or fail()).
    void setVideo(const std::string& file, std::int64_t frames, std::int64_t dropped);

    [[nodiscard]] const TakeInfo& info() const { return info_; }

private:
    void writeSidecar();

    TakeMeta meta_;
    TakeInfo info_;
    std::int64_t mono_start_ns_ = 0;
    std::int64_t first_ts_ns_ = -1;
    std::int64_t last_ts_ns_ = 0;
    std::optional<CsvWriter> weights_;
    std::optional<CsvWriter> markers_;
    std::optional<LiveLinkCsvWriter> livelink_;
    std::chrono::steady_clock::time_point last_sync_;
    bool closed_ = false;
};

// Every take under root, newest first. Unreadable sidecars are skipped.
std::vector<TakeInfo> listTakes(const std::string& root);

// Closes takes a crash left in state "recording" (see above); returns those it recovered.
// With `layout`, a CSV cut off before its header line was on the disk gets the header back when
// the take was made with the same config (`config_hash`).
std::vector<TakeInfo> recoverTakes(const std::string& root, const Layout* layout = nullptr,
                                   const std::string& config_hash = "");

// Free space on the file system holding `dir` (or its nearest existing parent), in bytes; -1
// when it cannot be told. `read_only` (optional) says whether that file system is mounted so.
std::int64_t freeBytes(const std::string& dir, bool* read_only = nullptr);

}  // namespace facebox
