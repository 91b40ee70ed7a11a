// The JSON and Prometheus texts of the HTTP API (docs/API.md), built from the daemon's status
// snapshot and the network loop's own counters. Pure functions: the network loop calls them,
// tests check them without sockets.
#pragma once

#include <nlohmann/json.hpp>

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "firmware-app/config/config.hpp"
#include "firmware-app/daemon/daemon.hpp"
#include "firmware-app/net/discovery.hpp"
#include "pipeline/pipeline.hpp"

namespace facebox::net {

// Capture timestamp -> UDP send latency: a fixed-bucket histogram for /metrics and the last
// 1024 samples for p50 / p99 in /api/status. Used by the network loop's thread only.
class LatencyStats {
  public:
    static constexpr std::array<double, 11> kBucketsMs = {0.5, 1, 2, 5, 10, 20, 35, 50, 100, 200, 500};
    void add(double ms);
    // Percentile (0..100) of the recent samples; 0 when there are none.
    [[nodiscard]] double percentile(double p) const;
    [[nodiscard]] std::uint64_t count() const { return count_; }
    [[nodiscard]] double sumMs() const { return sum_ms_; }
    // Cumulative counts per bucket (Prometheus `le`), then +Inf.
    [[nodiscard]] std::array<std::uint64_t, kBucketsMs.size() + 1> cumulative() const;

  private:
    std::array<std::uint64_t, kBucketsMs.size() + 1> buckets_{};
    std::vector<double> recent_ = std::vector<double>(1024, 0.0);
    std::size_t recent_next_ = 0;
    std::size_t recent_size_ = 0;
    std::uint64_t count_ = 0;
    double sum_ms_ = 0.0;
};

struct OutputStats {
    std::string type;    // "vmc" | "osc" | "livelink"
    std::string target;  // "host:port"
    std::uint64_t packets = 0;
    std::uint64_t errors = 0;
    std::string last_error;
};

struct WebSocketClientStats {
    std::string peer;  // "192.168.1.20:51234"
    std::uint64_t sent = 0;
    std::uint64_t dropped = 0;  // frames skipped because it read too slowly
};

// What the network loop adds to the daemon's status.
// The OSC remote (net/remote_control).
struct RemoteStats {
    bool enabled = false;
    std::string listen;          // bound address ("" when not listening)
    std::string error;           // why it is not listening
    std::uint64_t received = 0;  // OSC messages handled
    std::uint64_t refused = 0;   // datagrams from senders outside [remote] allow
    std::uint64_t bad = 0;       // not OSC, or unknown verbs / wrong arguments
    std::string send_target;     // where answers go ("" = the sender)
    int livelink_addresses = 0;  // added by /AddLiveLinkAddress
    int transfers = 0;           // /Transport files being sent now
};

struct NetStats {
    std::vector<OutputStats> outputs;
    int websocket_clients = 0;
    std::vector<WebSocketClientStats> clients;  // as of the last frame sent
    std::uint64_t websocket_messages = 0;
    std::uint64_t websocket_dropped = 0;
    std::uint64_t http_requests = 0;
    std::uint64_t http_errors = 0;  // 4xx and 5xx answers
    int http_connections = 0;          // open TCP connections (HTTP, WebSocket, MJPEG)
    int max_clients = 0;               // the cap in effect (http.max_clients, fitted to fds)
    std::uint64_t http_refused = 0;    // connections refused by the caps (503)
    std::uint64_t accept_errors = 0;   // accept() failures (out of file descriptors...)
    std::uint64_t preview_frames = 0;
    double latency_p50_ms = 0.0;
    double latency_p99_ms = 0.0;
    const LatencyStats* latency = nullptr;  // for the histogram in /metrics
    bool auth_required = false;
    RemoteStats remote;
    DiscoveryStatus discovery;  // state "off" when [box] advertise = false
};

nlohmann::json takeJson(const TakeInfo& take);
nlohmann::json calibrationJson(const CalibrationStatus& c, int capture_frames);
// The status's "timecode" object: rate, source, current, clock {...}, ltc {...}, warning.
nlohmann::json timecodeJson(const TimecodeStatus& t);
// GET /api/status
nlohmann::json statusJson(const DaemonStatus& s, const Config& config, const NetStats& net);
// GET /api/weights. Ordered: the weights keep the config's order (so do stream messages).
nlohmann::ordered_json weightsJson(const FrameResult& r, const Layout& layout);
// One /api/stream message.
std::string frameMessage(const FrameResult& r, const Layout& layout);
// GET /metrics (Prometheus text exposition format 0.0.4).
std::string metricsText(const DaemonStatus& s, const Config& config, const NetStats& net);

}  // namespace facebox::net
