// The [[output]] receivers (SPEC section 5): one UDP socket each, the frame encoded by its
// FrameEncoder (net/udp_encoders.hpp) and sent with non-blocking send_to, so a full socket
// buffer or an unreachable target is an error counted, never a wait. A host name is resolved
// on the loop and retried every 5 s; until then its frames count as errors. Loop thread only,
// but for stats().
#pragma once

#include <boost/asio/io_context.hpp>

#include <cstdint>
#include <memory>
#include <string>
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

    // Live Link Face's remote verbs (net/remote_control), loop thread: a Live Link output to
    // host:port (a numeric address) until cleared; their subject ("" = the box name); whether
    // the Live Link outputs (the config's and these) send at all.
    void addLiveLink(const std::string& host, std::uint16_t port, const std::string& subject);
    void clearAddedLiveLink();
    void setAddedSubject(const std::string& subject);
    void setLiveLinkStreaming(bool on);

    struct Impl;

  private:
    std::shared_ptr<Impl> impl_;
};

}  // namespace facebox::net
