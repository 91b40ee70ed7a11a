// A take's Live Link Face CSV (issue 14): the file Epic's Live Link Face app records and
// Unreal's importer reads (docs/STAGE.md), beside the take's own CSVs:
//   Timecode,BlendShapeCount,EyeBlinkLeft,...,RightEyeRoll        (61 names, protocols.md)
//   hh:mm:ss:ff.mmm,61,<61 values>
// Every row the same width: the values facebox does not measure are 0 (LiveLinkValues).
// Named <Slate>_<Take>_<Subject>.csv as the app names its takes. Written, synced and cut back
// after a crash like the take's other CSVs (storage/takes).
#pragma once

#include <array>
#include <optional>
#include <string>

#include "firmware-app/storage/csv.hpp"
#include "firmware-app/storage/livelink_values.hpp"
#include "pipeline/layout.hpp"
#include "pipeline/pipeline.hpp"

namespace facebox {

// "<Slate>_<Take>_<Subject>.csv", each part with what a file name must not hold replaced by
// '_' (the app keeps spaces; so does this).
std::string liveLinkCsvName(const std::string& slate, int take, const std::string& subject);

// The header's columns: "Timecode", "BlendShapeCount", then the 61 names.
std::vector<std::string> liveLinkCsvColumns();

class LiveLinkCsvWriter {
  public:
    // Throws IoError when the file cannot be made; writes the header.
    LiveLinkCsvWriter(const std::string& path, const Layout& layout);
    void add(const FrameResult& frame);  // a row; allocation-free once warm
    void sync() { csv_.sync(); }
    void commit() { csv_.commit(); }
    [[nodiscard]] const std::string& path() const { return csv_.path(); }

  private:
    CsvWriter csv_;
    LiveLinkValues map_;
    std::array<float, kLiveLinkValueCount> values_{};
};

}  // namespace facebox
