// The two streams a connection can become (docs/API.md), and the hub that feeds them on the
// network loop:
//   /api/stream     WebSocket, one JSON message per solved frame. Each client holds at most one
//                   message in flight and one pending; a newer frame replaces the pending one
//                   (counted as dropped), so a stalled client costs nothing but its own frames.
//                   Client messages are capped (4 KiB: the API reads none but pings and close
//                   frames); 20 s of silence (pings unanswered) or a write stuck 10 s closes it.
//   /preview.mjpeg  multipart JPEG parts, pushed when the preview service has a new picture
//                   (never polled); a viewer still writing the last one gets the newest next.
// Loop thread only, but for stats() and mjpegViewers().
#pragma once

#include <boost/asio/io_context.hpp>
#include <boost/beast/core/tcp_stream.hpp>

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "firmware-app/config/config.hpp"
#include "firmware-app/net/api_json.hpp"
#include "firmware-app/net/connections.hpp"
#include "firmware-app/net/router.hpp"
#include "pipeline/pipeline.hpp"

namespace facebox::net {

class WsSession;
class MjpegSession;

using Jpeg = std::shared_ptr<const std::vector<std::uint8_t>>;

struct StreamStats {
    int websocket_clients = 0;
    std::vector<WebSocketClientStats> clients;  // as of the last frame sent
    std::uint64_t websocket_messages = 0;
    std::uint64_t websocket_dropped = 0;
    int mjpeg_viewers = 0;
};

class StreamHub {
  public:
    // `on_viewers` is told the number of MJPEG viewers whenever it changes (the preview
    // service renders only while someone watches).
    StreamHub(boost::asio::io_context& ioc, const Config& config,
              std::function<void(int viewers)> on_viewers);
    ~StreamHub();
    StreamHub(const StreamHub&) = delete;
    StreamHub& operator=(const StreamHub&) = delete;

    // Takes the connection over after the HTTP server read `request` (the WebSocket handshake
    // needs it).
    void addWebSocket(boost::beast::tcp_stream&& stream, Request request,
                      std::unique_ptr<ConnectionSlot> slot);
    void addMjpeg(boost::beast::tcp_stream&& stream, std::unique_ptr<ConnectionSlot> slot);

    // One solved frame to every WebSocket client (encoded once, only when there is one).
    void broadcast(const FrameResult& frame);
    // A new preview picture to every MJPEG viewer.
    void offerJpeg(const Jpeg& jpeg);
    // Closes every stream (the service is stopping).
    void closeAll();

    [[nodiscard]] StreamStats stats() const;  // any thread

    // For the sessions.
    struct Shared;

  private:
    std::shared_ptr<Shared> shared_;
    Jpeg latest_;  // loop thread
};

}  // namespace facebox::net
