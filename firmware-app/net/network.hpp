// The network side of the daemon (SPEC section 5, docs/API.md): one Asio loop on one thread
// for HTTP (Boost.Beast), the /api/stream WebSocket and the UDP outputs, plus two helpers
// that keep slow work off that loop:
//
//   pump thread     pops the daemon's "network" consumer queue (2 results, drop oldest) and
//                   hands the newest result to the loop (latest wins: at most one posted)
//   preview thread  while someone watches /preview.mjpeg or asked for /snapshot.jpg, takes
//                   the daemon's preview copy at most http.preview_fps times a second and
//                   renders + JPEG-encodes it (net/preview.hpp)
//
// On the loop, each result is encoded for every [[output]] (net/udp_encoders.hpp) and sent
// with non-blocking send_to on its own UDP socket: a full socket buffer or an unreachable
// target is an error counted, never a wait. The capture-to-send latency is measured there.
// Each WebSocket client holds at most one message in flight and one pending; a newer frame
// replaces the pending one (counted as dropped), so a stalled client costs nothing but its
// own frames. Nothing here ever waits on the pipeline, nor the pipeline on it.
#pragma once

#include <cstdint>
#include <memory>

#include "firmware-app/config.hpp"
#include "firmware-app/daemon.hpp"
#include "firmware-app/net/api_json.hpp"

namespace facebox::net {

class NetworkService {
  public:
    // Binds http.listen (throws facebox::Error naming the address when it cannot), opens the
    // UDP outputs and registers the consumer queue with the daemon: call before daemon.run().
    NetworkService(Daemon& daemon, const Config& config);
    ~NetworkService();
    NetworkService(const NetworkService&) = delete;
    NetworkService& operator=(const NetworkService&) = delete;

    void start();
    void stop();  // closes every connection; idempotent

    // The bound TCP port (http.listen may say port 0 in tests).
    [[nodiscard]] std::uint16_t port() const;
    [[nodiscard]] NetStats stats() const;  // thread-safe snapshot

    struct Impl;

  private:
    std::shared_ptr<Impl> impl_;
};

// "host:port", "[v6]:port" or "host" (default_port) -> host and port. Throws facebox::Error.
std::pair<std::string, std::uint16_t> splitHostPort(const std::string& text, std::uint16_t default_port);

// Constant-time comparison of a presented token with the configured one.
bool tokenMatches(std::string_view presented, std::string_view expected);

}  // namespace facebox::net
