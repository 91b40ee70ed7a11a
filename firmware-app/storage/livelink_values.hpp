// The 61 values of Live Link Face, in the order of its packet (protocols.md section 1): the 52
// ARKit shapes in PascalCase, then the head's and the eyes' yaw, pitch and roll as degrees/180.
// One mapping from a facebox frame to them, shared by the Live Link packet
// (net/udp_encoders) and the take's Live Link Face CSV (storage/livelink_csv), so the two can
// never disagree. Weights are clamped to [0, 1] (NaN -> 0); what facebox does not measure
// (head rotation, eye roll, shapes the layout lacks) is 0.
#pragma once

#include <array>
#include <cstddef>
#include <string_view>
#include <vector>

#include "pipeline/layout.hpp"
#include "pipeline/pipeline.hpp"

namespace facebox {

inline constexpr std::size_t kLiveLinkValueCount = 61;
inline constexpr std::size_t kLiveLinkShapeCount = 52;  // then the 9 rotations

const std::array<std::string_view, kLiveLinkValueCount>& liveLinkValueNames();

class LiveLinkValues {
  public:
    // mirror: every Left/Right pair swapped, and the eyes' yaw negated (the [[output]]'s
    // mirror switch; a take's CSV is never mirrored).
    LiveLinkValues(const Layout& layout, bool mirror);
    // Allocation-free.
    void fill(const FrameResult& frame, std::array<float, kLiveLinkValueCount>& values) const;

  private:
    std::vector<int> slots_;      // per channel (outputChannelNames()): its value, or -1
    std::vector<int> eye_slots_;  // per Layout::eyes: the index of its yaw value
    bool mirror_ = false;
};

}  // namespace facebox
