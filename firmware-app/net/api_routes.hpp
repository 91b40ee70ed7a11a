// The routes of the HTTP API (docs/API.md) on a Router: status, weights, metrics, the
// snapshot, the two streams, calibration, takes and profiles. Every handler reads the box
// through BoxApi and answers on the network loop: a command's answer comes back from the
// daemon's threads through `on_loop`, never by polling a future.
#pragma once

#include <functional>
#include <memory>

#include "firmware-app/config/config.hpp"
#include "firmware-app/net/api_json.hpp"
#include "firmware-app/net/box_api.hpp"
#include "firmware-app/net/router.hpp"

namespace facebox::net {

using Jpeg = std::shared_ptr<const std::vector<std::uint8_t>>;

struct ApiContext {
    BoxApi& box;
    const Config& config;
    // Runs `work` on the network loop (command answers arrive on the daemon's threads).
    std::function<void(std::function<void()> work)> on_loop;
    // A fresh preview picture (or the last one, or none) within about a second, on the loop.
    std::function<void(std::function<void(Jpeg)> done)> snapshot;
    // The network's own counters, for /api/status and /metrics.
    std::function<NetStats()> stats;
};

void addApiRoutes(Router& router, std::shared_ptr<const ApiContext> context);

}  // namespace facebox::net
