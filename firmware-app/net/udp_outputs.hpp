// The [[output]] receivers (SPEC section 5): one UDP socket each, the frame encoded by its
// FrameEncoder (net/udp_encoders.hpp) and sent with non-blocking send_to, so a full socket
// buffer or an unreachable target is an error counted, never a wait. A host name is resolved
// on the loop and retried every 5 s; until then its frames count as errors. Loop thread only,
// but for stats().
#pragma once

#include <boost/asio/io_context.hpp>

#include <memory>
#include <vector>

#include "firmware-app/config/config.hpp"
#include "firmware-app/net/api_json.hpp"
#include "pipeline/pipeline.hpp"

namespace facebox::net {

class UdpOutputs {
  public:
    UdpOutputs(boost::asio::io_context& ioc, const Config& config);
    ~UdpOutputs();
    UdpOutputs(const UdpOutputs&) = delete;
    UdpOutputs& operator=(const UdpOutputs&) = delete;

    void start();  // resolving begins (posted on the loop)
    void stop();   // closes the sockets (on the loop, or after it stopped)
    // One frame to every output; `fps` is the camera's rate (Live Link's frame rate field).
    void send(const FrameResult& frame, double fps);
    [[nodiscard]] std::vector<OutputStats> stats() const;  // any thread

    struct Impl;

  private:
    std::shared_ptr<Impl> impl_;
};

}  // namespace facebox::net
