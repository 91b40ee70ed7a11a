// WebSocket and MJPEG streams (see streams.hpp).
#include "firmware-app/net/streams.hpp"

#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/websocket.hpp>

#include <array>

#include "hal/clock.hpp"

namespace facebox::net {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace websocket = beast::websocket;
using namespace std::chrono_literals;

namespace {

constexpr const char* kServer = "facebox";
// The API's own client messages are tiny (nothing is read from /api/stream clients but pings
// and close frames): a message longer than this is an attack or a bug, and is cut off.
constexpr std::size_t kWebSocketMessageLimit = 4096;
// A WebSocket write stuck this long (the client's window full, it reads nothing) means a client
// that is gone or hostile: its connection is closed.
constexpr std::int64_t kStalledWriteNs = 10'000'000'000;
// A viewer that takes longer than this for one MJPEG part is gone.
constexpr auto kPartTimeout = 10s;

}  // namespace

struct StreamHub::Shared {
    asio::io_context& ioc;
    Layout layout;
    std::function<void(int)> on_viewers;
    std::vector<std::weak_ptr<WsSession>> websockets;  // loop thread
    std::vector<std::weak_ptr<MjpegSession>> viewers;  // loop thread
    std::atomic<int> ws_open{0};
    std::atomic<int> mjpeg_open{0};
    mutable std::mutex stats_mutex;
    StreamStats counters;  // messages, dropped, clients (under stats_mutex)

    Shared(asio::io_context& i, const Config& c, std::function<void(int)> v)
        : ioc(i), layout(c.layout), on_viewers(std::move(v)) {}
    void viewersChanged(int delta) {
        const int now = mjpeg_open += delta;
        if (on_viewers) on_viewers(now);
    }
};

// ---- WebSocket: /api/stream ---------------------------------------------------------------

class WsSession : public std::enable_shared_from_this<WsSession> {
  public:
    WsSession(beast::tcp_stream&& stream, std::shared_ptr<StreamHub::Shared> hub,
              std::unique_ptr<ConnectionSlot> slot)
        : ws_(std::move(stream)), hub_(std::move(hub)), slot_(std::move(slot)) {
        beast::error_code ec;
        const auto ep = beast::get_lowest_layer(ws_).socket().remote_endpoint(ec);
        if (!ec) peer_ = ep.address().to_string() + ":" + std::to_string(ep.port());
        ws_.read_message_max(kWebSocketMessageLimit);
    }
    ~WsSession() { markClosed(); }

    void run(Request req) {
        beast::get_lowest_layer(ws_).expires_never();
        // A small kernel send buffer: a client that stops reading holds a few frames in the
        // kernel, not seconds of them, so when it reads again it gets fresh frames (latency
        // that creeps up is the classic failure of face streaming tools), and its drops show.
        beast::error_code ec;
        beast::get_lowest_layer(ws_).socket().set_option(asio::socket_base::send_buffer_size(32 * 1024), ec);
        // A client that sends nothing at all for 20 s (not even the pong to our ping, which
        // every browser answers by itself) is gone: the connection is closed.
        websocket::stream_base::timeout timeouts{};
        timeouts.handshake_timeout = 10s;
        timeouts.idle_timeout = 20s;
        timeouts.keep_alive_pings = true;
        ws_.set_option(timeouts);
        ws_.set_option(websocket::stream_base::decorator([](websocket::response_type& res) {
            res.set(http::field::server, kServer);
        }));
        ws_.async_accept(req, [self = shared_from_this()](beast::error_code ec) {
            if (ec) {
                self->shutdown();
                return;
            }
            self->ws_.text(true);
            self->hub_->websockets.push_back(self);
            self->counted_ = true;
            ++self->hub_->ws_open;
            self->read();
        });
    }

    // Newest wins: one message in flight, one pending.
    void send(const std::shared_ptr<const std::string>& message) {
        if (closed_) return;
        if (writing_ && monotonicNowNs() - write_started_ns_ > kStalledWriteNs) {
            shutdown();  // it has read nothing for 10 s
            return;
        }
        if (writing_) {
            if (pending_) {
                ++dropped_;
                std::lock_guard lock(hub_->stats_mutex);
                ++hub_->counters.websocket_dropped;
            }
            pending_ = message;
            return;
        }
        write(message);
    }
    // Closed for good: the socket too, which ends any read or write still pending, so the
    // session (and its descriptor) goes as soon as their handlers have run.
    void shutdown() {
        markClosed();
        beast::error_code ec;
        beast::get_lowest_layer(ws_).socket().close(ec);
    }
    [[nodiscard]] bool open() const { return !closed_; }
    [[nodiscard]] WebSocketClientStats stats() const { return {peer_, sent_, dropped_}; }

  private:
    void markClosed() {
        closed_ = true;
        if (counted_) {
            counted_ = false;
            --hub_->ws_open;
        }
    }
    void write(const std::shared_ptr<const std::string>& message) {
        writing_ = true;
        write_started_ns_ = monotonicNowNs();
        in_flight_ = message;
        ws_.async_write(asio::buffer(*in_flight_),
                        [self = shared_from_this()](beast::error_code ec, std::size_t) {
                            self->writing_ = false;
                            self->in_flight_.reset();
                            if (ec) {
                                self->shutdown();
                                return;
                            }
                            ++self->sent_;
                            {
                                std::lock_guard lock(self->hub_->stats_mutex);
                                ++self->hub_->counters.websocket_messages;
                            }
                            if (self->pending_) {
                                auto next = std::move(self->pending_);
                                self->pending_.reset();
                                self->write(next);
                            }
                        });
    }
    void read() {
        // Clients send nothing we need; reading keeps pings, pongs and close working. A close
        // frame, a message over the limit, a timeout or a reset all end the connection here.
        ws_.async_read(buffer_, [self = shared_from_this()](beast::error_code ec, std::size_t) {
            if (ec) {
                self->shutdown();
                return;
            }
            self->buffer_.consume(self->buffer_.size());
            self->read();
        });
    }

    websocket::stream<beast::tcp_stream> ws_;
    std::shared_ptr<StreamHub::Shared> hub_;
    std::unique_ptr<ConnectionSlot> slot_;
    beast::flat_buffer buffer_;
    std::shared_ptr<const std::string> in_flight_;
    std::shared_ptr<const std::string> pending_;
    std::int64_t write_started_ns_ = 0;
    bool writing_ = false;
    bool closed_ = false;
    bool counted_ = false;
    std::uint64_t sent_ = 0;
    std::uint64_t dropped_ = 0;
    std::string peer_;
};

// ---- /preview.mjpeg ---------------------------------------------------------------------------

class MjpegSession : public std::enable_shared_from_this<MjpegSession> {
  public:
    MjpegSession(beast::tcp_stream&& stream, std::shared_ptr<StreamHub::Shared> hub,
                 std::unique_ptr<ConnectionSlot> slot)
        : stream_(std::move(stream)), hub_(std::move(hub)), slot_(std::move(slot)) {}
    ~MjpegSession() {
        if (counted_) hub_->viewersChanged(-1);
    }

    void run(const Jpeg& first) {
        header_ =
            "HTTP/1.1 200 OK\r\nServer: facebox\r\nContent-Type: multipart/x-mixed-replace; "
            "boundary=frame\r\nCache-Control: no-cache, no-store\r\nPragma: no-cache\r\n"
            "Connection: close\r\n\r\n";
        pending_ = first;
        writing_ = true;
        stream_.expires_after(kPartTimeout);
        asio::async_write(stream_, asio::buffer(header_),
                          [self = shared_from_this()](beast::error_code ec, std::size_t) {
                              self->writing_ = false;
                              if (ec) return self->close();
                              self->counted_ = true;
                              self->hub_->viewers.push_back(self);
                              self->hub_->viewersChanged(+1);
                              self->next();
                          });
        // The client sends nothing; a read notices it going away while no picture comes.
        stream_.socket().async_wait(asio::socket_base::wait_read,
                                    [self = shared_from_this()](beast::error_code) { self->close(); });
    }
    void offer(const Jpeg& jpeg) {
        if (closed_) return;
        pending_ = jpeg;  // newest wins
        if (!writing_) next();
    }
    void close() {
        if (closed_) return;
        closed_ = true;
        beast::error_code ec;
        stream_.socket().close(ec);
    }
    [[nodiscard]] bool open() const { return !closed_; }

  private:
    void next() {
        if (closed_ || !pending_) return;
        current_ = std::move(pending_);
        pending_.reset();
        part_header_ = "--frame\r\nContent-Type: image/jpeg\r\nContent-Length: " +
                       std::to_string(current_->size()) + "\r\n\r\n";
        const std::array<asio::const_buffer, 3> buffers = {
            asio::buffer(part_header_), asio::buffer(*current_), asio::buffer("\r\n", 2)};
        writing_ = true;
        stream_.expires_after(kPartTimeout);
        asio::async_write(stream_, buffers,
                          [self = shared_from_this()](beast::error_code ec, std::size_t) {
                              self->writing_ = false;
                              self->current_.reset();
                              if (ec) return self->close();
                              self->next();
                          });
    }

    beast::tcp_stream stream_;
    std::shared_ptr<StreamHub::Shared> hub_;
    std::unique_ptr<ConnectionSlot> slot_;
    std::string header_;
    std::string part_header_;
    Jpeg current_;
    Jpeg pending_;
    bool writing_ = false;
    bool closed_ = false;
    bool counted_ = false;
};

// ---- the hub ----------------------------------------------------------------------------------

StreamHub::StreamHub(asio::io_context& ioc, const Config& config,
                     std::function<void(int)> on_viewers)
    : shared_(std::make_shared<Shared>(ioc, config, std::move(on_viewers))) {}

StreamHub::~StreamHub() = default;

void StreamHub::addWebSocket(beast::tcp_stream&& stream, Request request,
                             std::unique_ptr<ConnectionSlot> slot) {
    std::make_shared<WsSession>(std::move(stream), shared_, std::move(slot))->run(std::move(request));
}

void StreamHub::addMjpeg(beast::tcp_stream&& stream, std::unique_ptr<ConnectionSlot> slot) {
    // The newest picture, so a new viewer sees something at once.
    std::make_shared<MjpegSession>(std::move(stream), shared_, std::move(slot))->run(latest_);
}

void StreamHub::broadcast(const FrameResult& frame) {
    std::erase_if(shared_->websockets, [](const std::weak_ptr<WsSession>& w) {
        auto s = w.lock();
        return !s || !s->open();
    });
    if (shared_->websockets.empty()) return;
    const auto message = std::make_shared<const std::string>(frameMessage(frame, shared_->layout));
    std::vector<WebSocketClientStats> clients;
    clients.reserve(shared_->websockets.size());
    for (const auto& w : shared_->websockets) {
        if (auto s = w.lock()) {
            s->send(message);
            clients.push_back(s->stats());
        }
    }
    std::lock_guard lock(shared_->stats_mutex);
    shared_->counters.clients = std::move(clients);
}

void StreamHub::offerJpeg(const Jpeg& jpeg) {
    latest_ = jpeg;
    std::erase_if(shared_->viewers, [](const std::weak_ptr<MjpegSession>& w) {
        auto s = w.lock();
        return !s || !s->open();
    });
    for (const auto& w : shared_->viewers) {
        if (auto s = w.lock()) s->offer(jpeg);
    }
}

void StreamHub::closeAll() {
    for (const auto& w : shared_->websockets) {
        if (auto s = w.lock()) s->shutdown();
    }
    for (const auto& w : shared_->viewers) {
        if (auto s = w.lock()) s->close();
    }
}

StreamStats StreamHub::stats() const {
    StreamStats s;
    {
        std::lock_guard lock(shared_->stats_mutex);
        s = shared_->counters;
    }
    s.websocket_clients = shared_->ws_open.load();
    s.mjpeg_viewers = shared_->mjpeg_open.load();
    if (s.websocket_clients == 0) s.clients.clear();
    return s;
}

}  // namespace facebox::net
