// The UDP output encoders (SPEC section 5, /work/shared/protocols.md): one solved frame in, the
// datagrams of one [[output]] out. Pure: no sockets, no clock; the network loop sends what
// encode() produced to the output's target.
//   vmc       VMC protocol (OSC, liblo): /VMC/Ext/OK, /VMC/Ext/T, /VMC/Ext/Blend/Val per
//             blendshape, /VMC/Ext/Blend/Apply last, in one or more bundles of <= 1400 bytes.
//   osc       plain OSC (liblo): <prefix>/<name> f per blendshape, then <prefix>/frame i f,
//             bundled and split the same way.
//   livelink  the packet of Epic's Live Link Face app, hand-written (protocols.md section 1); its
//             frame time is the frame's timecode: frame of day, sub-frame, rate/1.
// Weights are clamped to [0, 1] (NaN -> 0). Frames that are not solved (animated weights while
// calibrating) are encoded like any other: whether to send them is the caller's decision.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "firmware-app/config/config.hpp"
#include "pipeline/layout.hpp"
#include "pipeline/pipeline.hpp"

namespace facebox::net {

// Largest OSC datagram the encoders build: under Ethernet's 1472-byte UDP payload (1500 MTU
// minus IPv4 and UDP headers) with room for a VPN or PPPoE header, so no datagram fragments.
// A single message longer than this (absurdly long names) still goes out, alone in its bundle.
inline constexpr std::size_t kMaxOscDatagram = 1400;

// Turns one solved frame into the datagrams of one output. Used by one thread (the network
// loop); reuses its buffers, so steady state allocates little (liblo allocates its messages).
class FrameEncoder {
  public:
    virtual ~FrameEncoder() = default;
    // Clears `out` and appends the datagram(s) for this frame. fps: the camera rate (unused
    // since Live Link's frame time is the frame's timecode). The inner vectors of `out` are
    // reused when the caller keeps `out` between frames.
    virtual void encode(const FrameResult& frame, double fps,
                        std::vector<std::vector<std::uint8_t>>& out) = 0;
};

std::unique_ptr<FrameEncoder> makeFrameEncoder(const OutputConfig& output, const Layout& layout);

// The spelling a name is sent with. Camel: the config's spelling unchanged (ARKit names are
// camelCase). Pascal: first letter upper-cased. Underscore: a trailing "Left"/"Right" becomes
// "_L"/"_R" ("eyeBlinkLeft" -> "eyeBlink_L"); names without one are unchanged.
std::string styledName(const std::string& arkit_name, NameStyle style);

// vmc 39539 (a Marionette), osc 9000, livelink 11111.
int defaultPort(OutputType type);

// The 61 Live Link values' names in protocols.md section 1 order (52 ARKit PascalCase + 9
// rotations).
const std::array<std::string_view, 61>& liveLinkNames();

}  // namespace facebox::net
