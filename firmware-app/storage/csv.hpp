// CSV outputs of replay and of takes (SPEC section 2):
//   weights  frame,time_s,<blendshape>...          (layout order), then with [[eye]]s each
//            eye's seven channels (eyeBlinkLeft, ...) and its angles in radians
//            (leftEyeYaw, leftEyePitch, ...; pipeline/eye_solver.hpp)
//   markers  frame,time_s,<marker>_x,<marker>_y,... (layout order, tracked positions)
// A take's two CSVs end each row with the frame's timecode (column "timecode",
// hh:mm:ss:ff.mmm, docs/STAGE.md); replay's do not (replayed footage has no clock).
// A writer formats rows into a preallocated buffer (no allocation per row once warm). In
// atomic mode it writes PATH.partial and commit() fsyncs and renames it, so PATH exists only
// when complete; a writer destroyed without commit() removes its partial file.
#pragma once

#include <cstdint>
#include <cstdio>
#include <span>
#include <string>
#include <vector>

#include "pipeline/layout.hpp"
#include "pipeline/pipeline.hpp"
#include "pipeline/tracker.hpp"

namespace facebox {

// with_timecode: a last column "timecode" (a take's, hh:mm:ss:ff.mmm).
std::vector<std::string> weightColumns(const Layout& layout, bool with_timecode = false);
std::vector<std::string> markerColumns(const Layout& layout, bool with_timecode = false);

class CsvWriter {
public:
    CsvWriter(std::string path, bool atomic);
    ~CsvWriter();
    CsvWriter(const CsvWriter&) = delete;
    CsvWriter& operator=(const CsvWriter&) = delete;

    void header(std::span<const std::string> columns);
    void weightsRow(std::uint64_t frame, double time_s, std::span<const float> weights);
    // A frame's row of weightColumns(): its weights, eye channels and eye angles.
    void weightsRow(std::uint64_t frame, double time_s, const FrameResult& result);
    void markersRow(std::uint64_t frame, double time_s, std::span<const MarkerObservation> markers);
    // With the timecode column (takes): the row ends with the frame's "hh:mm:ss:ff.mmm".
    void markersRow(std::uint64_t frame, double time_s, const FrameResult& result);
    // Takes' CSVs end each row with a `timecode` column (weightColumns(layout, true)).
    void setTimecodeColumn(bool on) { timecode_column_ = on; }
    // Live Link Face's row: "hh:mm:ss:ff.mmm,<count>,<values>" (storage/livelink_csv).
    void liveLinkRow(const Timecode& tc, std::span<const float> values);
    void flush();   // to the kernel (fflush)
    void sync();    // flush and fdatasync: on the disk, survives a power cut
    void commit();  // flush, fsync, rename into place (atomic mode), close

    [[nodiscard]] const std::string& path() const { return path_; }

private:
    void begin(std::uint64_t frame, double time_s);
    void append(const char* s, std::size_t n);
    void appendNumber(double v, int decimals);
    void endRow();
    void appendTimecode(const Timecode& tc);

    std::string path_;
    std::string write_path_;
    bool atomic_;
    std::FILE* file_ = nullptr;
    std::vector<char> line_;
    std::size_t len_ = 0;
    bool timecode_column_ = false;
};

}  // namespace facebox
