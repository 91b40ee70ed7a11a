// The network side of the daemon (SPEC section 5, docs/API.md), wired together: one Asio loop
// on one thread ("fb-net") for
//   net/http_server  the HTTP server: caps, limits, sessions, refusals
//   net/router       the one route table and access rule (net/api_routes fills it)
//   net/streams      the /api/stream WebSocket clients and /preview.mjpeg viewers
//   net/udp_outputs  the [[output]] receivers (VMC, OSC, Live Link)
// and the preview service's thread ("fb-preview", net/preview_service), which renders only
// while someone watches. Every solved frame arrives through the daemon's "network" consumer
// queue, whose eventfd wakes the loop (no thread in between, nothing polled); the loop sends it
// to every output, measures the capture-to-send latency and broadcasts it to the WebSocket
// clients. Command answers are posted onto the loop by the daemon's threads. Nothing here ever
// waits on the pipeline, nor the pipeline on it.
#pragma once

#include <cstdint>
#include <memory>

#include "firmware-app/config/config.hpp"
#include "firmware-app/daemon/daemon.hpp"
#include "firmware-app/net/api_json.hpp"
#include "firmware-app/net/box_api.hpp"

namespace facebox::net {

class NetworkService {
  public:
    // Binds http.listen (throws facebox::Error naming the address when it cannot), opens the
    // UDP outputs and registers the consumer queue with the box: call before the box runs.
    NetworkService(Daemon& daemon, const Config& config);
    NetworkService(BoxApi& box, const Config& config);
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
    std::unique_ptr<BoxApi> own_box_;
    std::unique_ptr<Impl> impl_;
};

}  // namespace facebox::net
