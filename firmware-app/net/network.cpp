// HTTP, WebSocket and UDP on one Asio loop (see network.hpp, docs/API.md).
#include "firmware-app/net/network.hpp"

#include <pthread.h>
#include <spdlog/spdlog.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <time.h>

#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <atomic>
#include <chrono>
#include <filesystem>
#include <functional>
#include <mutex>
#include <optional>
#include <regex>
#include <thread>
#include <unordered_map>
#include <vector>

#include "firmware-app/net/preview.hpp"
#include "firmware-app/net/udp_encoders.hpp"
#include "firmware-app/takes.hpp"
#include "hal/clock.hpp"
#include "pipeline/error.hpp"
#include "web/web_assets.hpp"

namespace facebox::net {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
using tcp = asio::ip::tcp;
using udp = asio::ip::udp;
using nlohmann::json;
using namespace std::chrono_literals;

namespace {

constexpr std::size_t kBodyLimit = 64 * 1024;
constexpr std::size_t kHeaderLimit = 8 * 1024;
constexpr auto kRequestTimeout = 10s;
constexpr const char* kServer = "facebox";
// The API's own client messages are tiny (nothing is read from /api/stream clients but pings
// and close frames): a message longer than this is an attack or a bug, and is cut off.
constexpr std::size_t kWebSocketMessageLimit = 4096;
// A WebSocket write stuck this long (the client's window full, it reads nothing) means a client
// that is gone or hostile: its connection is closed.
constexpr std::int64_t kStalledWriteNs = 10'000'000'000;
// File descriptors kept free of connections for the camera, takes, profiles and libraries.
constexpr int kReservedFds = 64;
// Refused connections still draining their request before the close (so the 503 reaches the
// client instead of a reset); past this many they are closed at once.
constexpr int kMaxLingering = 64;
constexpr auto kAcceptBackoff = 100ms;

}  // namespace

std::pair<std::string, std::uint16_t> splitHostPort(const std::string& text,
                                                    std::uint16_t default_port) {
    std::string host = text;
    std::string port;
    if (!text.empty() && text.front() == '[') {
        const auto close = text.find(']');
        if (close == std::string::npos) throw Error("'" + text + "': missing ']'");
        host = text.substr(1, close - 1);
        if (close + 1 < text.size()) {
            if (text[close + 1] != ':') throw Error("'" + text + "': expected ':' after ']'");
            port = text.substr(close + 2);
        }
    } else if (const auto colon = text.rfind(':'); colon != std::string::npos) {
        if (text.find(':') != colon) throw Error("'" + text + "': write IPv6 addresses as [addr]:port");
        host = text.substr(0, colon);
        port = text.substr(colon + 1);
    }
    if (host.empty()) throw Error("'" + text + "': no host");
    if (port.empty()) return {host, default_port};
    char* end = nullptr;
    const long p = std::strtol(port.c_str(), &end, 10);
    if (end == port.c_str() || *end != '\0' || p < 0 || p > 65535) {
        throw Error("'" + text + "': bad port '" + port + "'");
    }
    return {host, static_cast<std::uint16_t>(p)};
}

bool tokenMatches(std::string_view presented, std::string_view expected) {
    // Every byte of the longer string is looked at whatever matches, so the time taken does
    // not tell an attacker how much of a guess was right.
    const std::size_t n = std::max(presented.size(), expected.size());
    unsigned diff = presented.size() == expected.size() ? 0U : 1U;
    for (std::size_t i = 0; i < n; ++i) {
        const unsigned char a = i < presented.size() ? static_cast<unsigned char>(presented[i]) : 0;
        const unsigned char b = i < expected.size() ? static_cast<unsigned char>(expected[i]) : 0;
        diff |= static_cast<unsigned>(a ^ b);
    }
    return diff == 0;
}

// ---- the service ------------------------------------------------------------------------

struct Response {
    http::status status = http::status::ok;
    std::string content_type = "application/json";
    std::string body;
    std::string file;  // when set: serve this file (body ignored)
    std::vector<std::pair<std::string, std::string>> headers;
};
using Request = http::request<http::string_body>;
using Reply = std::function<void(Response)>;

// Strings in answers may hold any bytes a client sent (a path, a take id): invalid UTF-8 is
// replaced (U+FFFD), never an exception.
template <class Json>
std::string dumpSafely(const Json& j) {
    return j.dump(-1, ' ', false, Json::error_handler_t::replace);
}

Response jsonResponse(const json& j, http::status status = http::status::ok) {
    Response r;
    r.status = status;
    r.body = dumpSafely(j);
    return r;
}
Response orderedJsonResponse(const nlohmann::ordered_json& j) {
    Response r;
    r.body = dumpSafely(j);
    return r;
}
Response errorResponse(http::status status, const std::string& message) {
    return jsonResponse(json{{"error", message}}, status);
}

class WsSession;
class MjpegSession;
class ConnectionSlot;

void nameThread(const char* name) { pthread_setname_np(pthread_self(), name); }

struct Output {
    OutputStats stats;
    std::unique_ptr<FrameEncoder> encoder;
    std::string host;
    std::uint16_t port = 0;
    std::optional<udp::endpoint> endpoint;
    std::unique_ptr<udp::socket> socket;
    std::vector<std::vector<std::uint8_t>> datagrams;
};

struct Route {
    http::verb method;
    std::regex pattern;
    bool changes_state;
    std::function<void(const Request&, const std::smatch&, Reply)> handler;
};

struct NetworkService::Impl : std::enable_shared_from_this<NetworkService::Impl> {
    Impl(Daemon& d, const Config& c) : daemon(d), config(c) {}

    Daemon& daemon;
    Config config;
    std::unique_ptr<asio::io_context> ioc = std::make_unique<asio::io_context>(1);
    std::optional<tcp::acceptor> acceptor;
    std::uint16_t bound_port = 0;
    std::vector<Route> routes;
    std::vector<Output> outputs;
    std::vector<std::weak_ptr<WsSession>> ws_sessions;  // loop thread only
    mutable std::mutex latency_mutex;  // the loop adds; stats() may read from any thread
    LatencyStats latency;
    std::shared_ptr<DropOldestQueue<FrameResult>> queue;

    std::thread io_thread, pump_thread, preview_thread;
    std::atomic<bool> running{false};

    // pump -> loop: latest wins, at most one post outstanding
    std::mutex frame_mutex;
    FrameResult pending_frame;
    bool frame_posted = false;
    FrameResult loop_frame;  // loop thread only
    double camera_fps = 0.0;  // loop thread only
    std::int64_t camera_fps_at_ns = 0;

    // preview
    std::atomic<int> preview_watchers{0};
    std::atomic<std::int64_t> snapshot_wanted_until_ns{0};
    mutable std::mutex jpeg_mutex;
    std::shared_ptr<const std::vector<std::uint8_t>> jpeg;
    std::uint64_t jpeg_seq = 0;

    // counters (loop thread writes, stats() reads under stats_mutex)
    mutable std::mutex stats_mutex;
    NetStats counters;

    // Connection caps (loop thread only, but `connections` is read by stats()).
    int max_clients = 0;
    std::unordered_map<std::string, int> clients_by_address;
    std::atomic<int> connections{0};
    std::atomic<int> ws_open{0};
    int lingering = 0;
    std::unique_ptr<asio::steady_timer> accept_timer;
    std::int64_t fd_warning_at_ns = 0;

    // --- setup ---
    void bind();
    void fitToFdLimit();
    void openOutputs();
    void buildRoutes();
    void accept();
    void onAccept(beast::error_code ec, tcp::socket socket);
    void refuse(tcp::socket socket, const std::string& why);

    // --- loop work ---
    void onFrame();
    void broadcast(const std::shared_ptr<const std::string>& message);
    void route(const Request& req, Reply reply);
    void routeUnguarded(const Request& req, Reply& reply);
    void pollSnapshot(std::uint64_t seq_before, Reply reply, int left);
    void resolveOutput(std::size_t i);
    NetStats snapshotStats() const;

    // --- threads ---
    void pumpLoop();
    void previewLoop();

    std::shared_ptr<const std::vector<std::uint8_t>> latestJpeg(std::uint64_t& seq) const {
        std::lock_guard lock(jpeg_mutex);
        seq = jpeg_seq;
        return jpeg;
    }
};

// ---- connections ---------------------------------------------------------------------------

// One open TCP connection as http.max_clients and http.max_clients_per_address count it. The
// HTTP session holds it, and hands it on with the socket to a WebSocket or MJPEG session, so a
// connection is counted once whatever it turns into, and uncounted when it closes.
class ConnectionSlot {
  public:
    ConnectionSlot(NetworkService::Impl& impl, std::string address)
        : impl_(&impl), address_(std::move(address)) {
        ++impl_->clients_by_address[address_];
        ++impl_->connections;
    }
    ~ConnectionSlot() {
        if (auto it = impl_->clients_by_address.find(address_); it != impl_->clients_by_address.end()) {
            if (--it->second <= 0) impl_->clients_by_address.erase(it);
        }
        --impl_->connections;
    }
    ConnectionSlot(const ConnectionSlot&) = delete;
    ConnectionSlot& operator=(const ConnectionSlot&) = delete;

  private:
    NetworkService::Impl* impl_;
    std::string address_;
};

// ---- WebSocket: /api/stream ---------------------------------------------------------------

class WsSession : public std::enable_shared_from_this<WsSession> {
  public:
    WsSession(beast::tcp_stream&& stream, std::shared_ptr<NetworkService::Impl> impl,
              std::unique_ptr<ConnectionSlot> slot)
        : ws_(std::move(stream)), impl_(std::move(impl)), slot_(std::move(slot)) {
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
            self->impl_->ws_sessions.push_back(self);
            self->counted_ = true;
            ++self->impl_->ws_open;
            self->read();
        });
    }

    // Loop thread. Newest wins: one message in flight, one pending.
    void send(const std::shared_ptr<const std::string>& message) {
        if (closed_) return;
        if (writing_ && monotonicNowNs() - write_started_ns_ > kStalledWriteNs) {
            shutdown();  // it has read nothing for 10 s
            return;
        }
        if (writing_) {
            if (pending_) {
                ++dropped_;
                std::lock_guard lock(impl_->stats_mutex);
                ++impl_->counters.websocket_dropped;
            }
            pending_ = message;
            return;
        }
        write(message);
    }
    [[nodiscard]] bool open() const { return !closed_; }
    [[nodiscard]] std::uint64_t dropped() const { return dropped_; }
    [[nodiscard]] std::uint64_t sent() const { return sent_; }
    [[nodiscard]] const std::string& peer() const { return peer_; }

  private:
    // Closed for good: the socket too, which ends any read or write still pending, so the
    // session (and its descriptor) goes as soon as their handlers have run.
    void shutdown() {
        markClosed();
        beast::error_code ec;
        beast::get_lowest_layer(ws_).socket().close(ec);
    }
    void markClosed() {
        if (!closed_) closed_ = true;
        if (counted_) {
            counted_ = false;
            --impl_->ws_open;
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
                                std::lock_guard lock(self->impl_->stats_mutex);
                                ++self->impl_->counters.websocket_messages;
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
    std::shared_ptr<NetworkService::Impl> impl_;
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
    MjpegSession(beast::tcp_stream&& stream, std::shared_ptr<NetworkService::Impl> impl,
                 std::unique_ptr<ConnectionSlot> slot)
        : stream_(std::move(stream)), timer_(stream_.get_executor()), impl_(std::move(impl)),
          slot_(std::move(slot)) {
        ++impl_->preview_watchers;
    }
    ~MjpegSession() { --impl_->preview_watchers; }

    void run() {
        header_ =
            "HTTP/1.1 200 OK\r\nServer: facebox\r\nContent-Type: multipart/x-mixed-replace; "
            "boundary=frame\r\nCache-Control: no-cache, no-store\r\nPragma: no-cache\r\n"
            "Connection: close\r\n\r\n";
        stream_.expires_after(kRequestTimeout);
        asio::async_write(stream_, asio::buffer(header_),
                          [self = shared_from_this()](beast::error_code ec, std::size_t) {
                              if (!ec) self->tick();
                          });
    }

  private:
    void tick() {
        std::uint64_t seq = 0;
        auto frame = impl_->latestJpeg(seq);
        if (frame && seq != last_seq_) {
            last_seq_ = seq;
            current_ = std::move(frame);
            part_header_ = "--frame\r\nContent-Type: image/jpeg\r\nContent-Length: " +
                           std::to_string(current_->size()) + "\r\n\r\n";
            const std::array<asio::const_buffer, 3> buffers = {
                asio::buffer(part_header_), asio::buffer(*current_), asio::buffer("\r\n", 2)};
            // A client that takes more than 10 s for one part is gone: the stream times out.
            stream_.expires_after(kRequestTimeout);
            asio::async_write(stream_, buffers,
                              [self = shared_from_this()](beast::error_code ec, std::size_t) {
                                  if (!ec) self->wait();
                              });
            return;
        }
        wait();
    }
    void wait() {
        const int fps = std::max(1, impl_->config.http.preview_fps);
        timer_.expires_after(std::chrono::milliseconds(1000 / fps / 2));
        timer_.async_wait([self = shared_from_this()](beast::error_code ec) {
            if (!ec && self->impl_->running) self->tick();
        });
    }

    beast::tcp_stream stream_;
    asio::steady_timer timer_;
    std::shared_ptr<NetworkService::Impl> impl_;
    std::unique_ptr<ConnectionSlot> slot_;
    std::string header_;
    std::string part_header_;
    std::shared_ptr<const std::vector<std::uint8_t>> current_;
    std::uint64_t last_seq_ = 0;
};

// ---- HTTP ---------------------------------------------------------------------------------

class HttpSession : public std::enable_shared_from_this<HttpSession> {
  public:
    HttpSession(tcp::socket&& socket, std::shared_ptr<NetworkService::Impl> impl,
                std::unique_ptr<ConnectionSlot> slot)
        : stream_(std::move(socket)), impl_(std::move(impl)), slot_(std::move(slot)) {}

    void run() { read(); }

  private:
    void read() {
        parser_.emplace();
        parser_->body_limit(kBodyLimit);
        parser_->header_limit(kHeaderLimit);
        stream_.expires_after(kRequestTimeout);
        http::async_read(stream_, buffer_, *parser_,
                         [self = shared_from_this()](beast::error_code ec, std::size_t) {
                             self->onRead(ec);
                         });
    }

    void onRead(beast::error_code ec) {
        if (ec == http::error::end_of_stream || ec == beast::error::timeout ||
            ec == asio::error::operation_aborted || ec == asio::error::connection_reset ||
            ec == asio::error::eof) {
            close();
            return;
        }
        if (ec) {
            // Malformed request: answer and close (the parser cannot resync on this stream).
            http::status status = http::status::bad_request;
            std::string message = "bad request: " + ec.message();
            if (ec == http::error::body_limit) {
                status = http::status::payload_too_large;
                message = "request body over " + std::to_string(kBodyLimit / 1024) + " KiB";
            } else if (ec == http::error::header_limit) {
                status = http::status::request_header_fields_too_large;
                message = "request headers over " + std::to_string(kHeaderLimit / 1024) + " KiB";
            }
            keep_alive_ = false;
            send(errorResponse(status, message), 11);
            return;
        }
        // Nothing a request holds may take the loop down: an unexpected error is a short 500
        // of ours (the library's text stays in the log), and the connection goes on.
        try {
            dispatch(parser_->release());
        } catch (const std::exception& e) {
            spdlog::error("http: internal error: {}", e.what());
            keep_alive_ = false;
            send(errorResponse(http::status::internal_server_error, "internal error"), version_);
        }
    }

    void dispatch(Request req) {
        keep_alive_ = req.keep_alive();
        version_ = req.version();
        const std::string target(req.target());
        const std::string path = target.substr(0, target.find('?'));
        if (path == "/api/stream") {
            if (!websocket::is_upgrade(req)) {
                send(errorResponse(http::status::upgrade_required,
                                   "/api/stream is a WebSocket: connect with ws://"),
                     version_);
                return;
            }
            std::make_shared<WsSession>(std::move(stream_), impl_, std::move(slot_))->run(std::move(req));
            return;
        }
        if (path == "/preview.mjpeg" && req.method() == http::verb::get) {
            std::make_shared<MjpegSession>(std::move(stream_), impl_, std::move(slot_))->run();
            return;
        }
        impl_->route(req, [self = shared_from_this()](Response r) {
            // Route handlers may answer later (a command's future); back onto the loop.
            asio::post(self->stream_.get_executor(), [self, r = std::move(r)]() mutable {
                self->send(std::move(r), self->version_);
            });
        });
    }

    void send(Response r, unsigned version) {
        {
            std::lock_guard lock(impl_->stats_mutex);
            ++impl_->counters.http_requests;
            if (static_cast<int>(r.status) >= 400) ++impl_->counters.http_errors;
        }
        auto decorate = [&](auto& res) {
            res.set(http::field::server, kServer);
            res.set(http::field::cache_control, "no-store");
            for (const auto& [k, v] : r.headers) res.set(k, v);
            res.keep_alive(keep_alive_);
        };
        if (!r.file.empty()) {
            beast::error_code ec;
            http::file_body::value_type body;
            body.open(r.file.c_str(), beast::file_mode::scan, ec);
            if (!ec) {
                auto res = std::make_shared<http::response<http::file_body>>(
                    std::piecewise_construct, std::make_tuple(std::move(body)),
                    std::make_tuple(r.status, version));
                res->set(http::field::content_type, r.content_type);
                decorate(*res);
                res->prepare_payload();
                write(res);
                return;
            }
            r = errorResponse(http::status::not_found, "no such file");
        }
        auto res = std::make_shared<http::response<http::string_body>>(r.status, version);
        res->set(http::field::content_type, r.content_type);
        decorate(*res);
        res->body() = std::move(r.body);
        res->prepare_payload();
        write(res);
    }

    template <class Message>
    void write(const std::shared_ptr<Message>& res) {
        stream_.expires_after(kRequestTimeout);
        http::async_write(stream_, *res,
                          [self = shared_from_this(), res](beast::error_code ec, std::size_t) {
                              if (ec || !self->keep_alive_) {
                                  self->close();
                                  return;
                              }
                              self->read();
                          });
    }

    void close() {
        beast::error_code ec;
        stream_.socket().shutdown(tcp::socket::shutdown_send, ec);
    }

    beast::tcp_stream stream_;
    beast::flat_buffer buffer_;
    std::optional<http::request_parser<http::string_body>> parser_;
    std::shared_ptr<NetworkService::Impl> impl_;
    std::unique_ptr<ConnectionSlot> slot_;
    bool keep_alive_ = false;
    unsigned version_ = 11;
};

// ---- routes --------------------------------------------------------------------------------

namespace {

// Waits for a command's future without blocking the loop: polls it every 5 ms.
void whenReady(asio::io_context& ioc, std::shared_future<std::string> future,
               std::function<void(std::string)> done, int attempts = 600) {
    if (future.wait_for(0s) == std::future_status::ready) {
        done(future.get());
        return;
    }
    if (attempts <= 0) {
        done("timed out waiting for the daemon");
        return;
    }
    auto timer = std::make_shared<asio::steady_timer>(ioc, 5ms);
    timer->async_wait([&ioc, timer, future, done = std::move(done), attempts](beast::error_code) mutable {
        whenReady(ioc, future, std::move(done), attempts - 1);
    });
}

bool validTakeId(const std::string& id) {
    static const std::regex re("^[A-Za-z0-9][A-Za-z0-9._-]*$");
    return id.size() < 200 && std::regex_match(id, re) && id.find("..") == std::string::npos;
}

}  // namespace

void NetworkService::Impl::buildRoutes() {
    auto add = [&](http::verb m, const char* pattern, bool changes, auto handler) {
        routes.push_back({m, std::regex(pattern), changes, std::move(handler)});
    };
    add(http::verb::get, "^/api/status$", false, [this](const Request&, const std::smatch&, Reply reply) {
        reply(jsonResponse(statusJson(daemon.status(), config, snapshotStats())));
    });
    add(http::verb::get, "^/api/weights$", false, [this](const Request&, const std::smatch&, Reply reply) {
        reply(orderedJsonResponse(weightsJson(daemon.status().latest, config.layout)));
    });
    add(http::verb::get, "^/metrics$", false, [this](const Request&, const std::smatch&, Reply reply) {
        Response r;
        r.content_type = "text/plain; version=0.0.4; charset=utf-8";
        r.body = metricsText(daemon.status(), config, snapshotStats());
        reply(std::move(r));
    });
    add(http::verb::get, "^/snapshot\\.jpg$", false, [this](const Request&, const std::smatch&, Reply reply) {
        // Ask the preview thread for a fresh frame and wait (on a timer) up to 1 s for it.
        std::uint64_t seq_before = 0;
        (void)latestJpeg(seq_before);
        snapshot_wanted_until_ns = monotonicNowNs() + 2'000'000'000;
        pollSnapshot(seq_before, std::move(reply), 50);
    });
    add(http::verb::post, "^/api/calibration/(rest|pose|back|reset)$", true,
        [this](const Request&, const std::smatch& m, Reply reply) {
            const std::string a = m[1];
            const CalibrationAction action = a == "rest"   ? CalibrationAction::Rest
                                             : a == "pose" ? CalibrationAction::Pose
                                             : a == "back" ? CalibrationAction::Back
                                                           : CalibrationAction::Reset;
            whenReady(*ioc, daemon.calibrate(action).share(), [this, reply](std::string error) {
                if (!error.empty()) {
                    reply(errorResponse(http::status::conflict, error));
                    return;
                }
                reply(jsonResponse(
                    {{"ok", true},
                     {"calibration", calibrationJson(daemon.status().calibration,
                                                     config.calibration.capture_frames)}}));
            });
        });
    add(http::verb::post, "^/api/takes/start$", true, [this](const Request& req, const std::smatch&, Reply reply) {
        std::string name;
        if (!req.body().empty()) {
            const json body = json::parse(req.body(), nullptr, false);
            if (body.is_discarded() || !body.is_object()) {
                reply(errorResponse(http::status::bad_request, "bad JSON: expected {\"name\": \"...\"}"));
                return;
            }
            if (body.contains("name")) {
                if (!body["name"].is_string()) {
                    reply(errorResponse(http::status::bad_request, "\"name\" must be a string"));
                    return;
                }
                name = body["name"].get<std::string>();
            }
        }
        whenReady(*ioc, daemon.startTake(name).share(), [this, reply](std::string error) {
            if (!error.empty()) {
                reply(errorResponse(http::status::conflict, error));
                return;
            }
            reply(jsonResponse({{"ok", true}, {"take", takeJson(daemon.status().take.current)}}));
        });
    });
    add(http::verb::post, "^/api/takes/stop$", true, [this](const Request&, const std::smatch&, Reply reply) {
        whenReady(*ioc, daemon.stopTake().share(), [this, reply](std::string error) {
            if (!error.empty()) {
                reply(errorResponse(http::status::conflict, error));
                return;
            }
            reply(jsonResponse({{"ok", true}, {"take", takeJson(daemon.status().take.current)}}));
        });
    });
    add(http::verb::get, "^/api/takes$", false, [this](const Request&, const std::smatch&, Reply reply) {
        json list = json::array();
        for (const TakeInfo& t : listTakes(config.recording.dir)) list.push_back(takeJson(t));
        reply(jsonResponse(list));
    });
    add(http::verb::get, "^/api/takes/([^/]+)/(weights\\.csv|markers\\.csv|take\\.json)$", false,
        [this](const Request&, const std::smatch& m, Reply reply) {
            const std::string id = m[1];
            const std::string file = m[2];
            const auto path = std::filesystem::path(config.recording.dir) / id / file;
            if (!validTakeId(id) || !std::filesystem::is_regular_file(path)) {
                reply(errorResponse(http::status::not_found, "no take '" + id + "'"));
                return;
            }
            Response r;
            r.file = path.string();
            r.content_type = file.ends_with(".csv") ? "text/csv; charset=utf-8" : "application/json";
            r.headers.emplace_back("Content-Disposition",
                                   "attachment; filename=\"" + id + "-" + file + "\"");
            reply(std::move(r));
        });
    add(http::verb::delete_, "^/api/takes/([^/]+)$", true, [this](const Request&, const std::smatch& m, Reply reply) {
        const std::string id = m[1];
        const auto dir = std::filesystem::path(config.recording.dir) / id;
        if (!validTakeId(id) || !std::filesystem::is_directory(dir)) {
            reply(errorResponse(http::status::not_found, "no take '" + id + "'"));
            return;
        }
        const DaemonStatus s = daemon.status();
        if (s.take.recording && s.take.current.id == id) {
            reply(errorResponse(http::status::conflict, "take '" + id + "' is recording: stop it first"));
            return;
        }
        std::error_code ec;
        std::filesystem::remove_all(dir, ec);
        if (ec) {
            reply(errorResponse(http::status::internal_server_error, ec.message()));
            return;
        }
        spdlog::info("take {} deleted over HTTP", id);
        reply(jsonResponse({{"ok", true}}));
    });
    add(http::verb::get, "^/api/profiles$", false, [this](const Request&, const std::smatch&, Reply reply) {
        json list = json::array();
        for (const ProfileEntry& p : daemon.profiles()) {
            list.push_back({{"name", p.name}, {"created_utc", p.created_utc}, {"active", p.active}});
        }
        reply(jsonResponse(list));
    });
    add(http::verb::post, "^/api/profiles/([^/]+)/activate$", true,
        [this](const Request&, const std::smatch& m, Reply reply) {
            whenReady(*ioc, daemon.activateProfile(m[1]).share(), [reply](std::string error) {
                if (!error.empty()) {
                    reply(errorResponse(error.rfind("no profile", 0) == 0 ? http::status::not_found
                                                                           : http::status::conflict,
                                        error));
                    return;
                }
                reply(jsonResponse({{"ok", true}}));
            });
        });
}

void NetworkService::Impl::pollSnapshot(std::uint64_t seq_before, Reply reply, int left) {
    std::uint64_t seq = 0;
    auto image = latestJpeg(seq);
    if ((image && seq != seq_before) || left <= 0) {
        if (!image) {
            reply(errorResponse(http::status::service_unavailable, "no preview yet"));
            return;
        }
        Response r;
        r.content_type = "image/jpeg";
        r.body.assign(image->begin(), image->end());
        reply(std::move(r));
        return;
    }
    auto timer = std::make_shared<asio::steady_timer>(*ioc, 20ms);
    timer->async_wait([self = shared_from_this(), timer, seq_before, reply = std::move(reply),
                       left](beast::error_code) mutable {
        self->pollSnapshot(seq_before, std::move(reply), left - 1);
    });
}

void NetworkService::Impl::route(const Request& req, Reply reply) {
    try {
        routeUnguarded(req, reply);
    } catch (const std::exception& e) {
        spdlog::error("http: internal error: {}", e.what());
        reply(errorResponse(http::status::internal_server_error, "internal error"));
    }
}

void NetworkService::Impl::routeUnguarded(const Request& req, Reply& reply) {
    const std::string target(req.target());
    const std::string path = target.substr(0, target.find('?'));
    bool path_known = false;
    for (const Route& r : routes) {
        std::smatch m;
        if (!std::regex_match(path, m, r.pattern)) continue;
        path_known = true;
        if (r.method != req.method()) continue;
        if (r.changes_state && !config.http.token.empty()) {
            const std::string auth(req[http::field::authorization]);
            constexpr std::string_view kBearer = "Bearer ";
            if (auth.rfind(kBearer, 0) != 0 ||
                !tokenMatches(std::string_view(auth).substr(kBearer.size()), config.http.token)) {
                Response r401 = errorResponse(http::status::unauthorized,
                                              "this box needs a token: Authorization: Bearer <http.token>");
                r401.headers.emplace_back("WWW-Authenticate", "Bearer realm=\"facebox\"");
                reply(std::move(r401));
                return;
            }
        }
        r.handler(req, m, reply);
        return;
    }
    if (path_known) {
        reply(errorResponse(http::status::method_not_allowed,
                            std::string(req.method_string()) + " is not allowed on " + path));
        return;
    }
    if (req.method() == http::verb::get || req.method() == http::verb::head) {
        // Static files only from the set embedded at build time: no file system, no traversal.
        if (const web::Asset* asset = web::findAsset(path)) {
            Response r;
            r.content_type = std::string(asset->content_type);
            r.body = std::string(asset->body);
            reply(std::move(r));
            return;
        }
    }
    reply(errorResponse(http::status::not_found, "no such page: " + path));
}

// ---- setup -------------------------------------------------------------------------------

void NetworkService::Impl::bind() {
    const auto [host, port] = splitHostPort(config.http.listen, 8080);
    beast::error_code ec;
    const auto address = asio::ip::make_address(host == "*" ? "0.0.0.0" : host, ec);
    if (ec) throw Error("http.listen '" + config.http.listen + "': not an IP address");
    const tcp::endpoint endpoint(address, port);
    acceptor.emplace(*ioc);
    acceptor->open(endpoint.protocol(), ec);
    if (!ec) acceptor->set_option(asio::socket_base::reuse_address(true), ec);
    if (!ec) acceptor->bind(endpoint, ec);
    if (!ec) acceptor->listen(asio::socket_base::max_listen_connections, ec);
    if (ec) throw Error("http.listen " + config.http.listen + ": " + ec.message());
    bound_port = acceptor->local_endpoint().port();
}

void NetworkService::Impl::openOutputs() {
    for (const OutputConfig& oc : config.outputs) {
        Output o;
        o.stats.type = outputTypeName(oc.type);
        o.stats.target = oc.target;
        o.encoder = makeFrameEncoder(oc, config.layout);
        const auto [host, port] = splitHostPort(oc.target, static_cast<std::uint16_t>(defaultPort(oc.type)));
        o.host = host;
        o.port = port;
        outputs.push_back(std::move(o));
    }
    // Resolve on the loop: a slow DNS never holds up the start, and an unresolved target just
    // counts its frames as errors until it resolves (retried every 5 s).
    for (std::size_t i = 0; i < outputs.size(); ++i) {
        asio::post(*ioc, [this, i] { resolveOutput(i); });
    }
}

void NetworkService::Impl::resolveOutput(std::size_t i) {
    auto resolver = std::make_shared<udp::resolver>(*ioc);
    resolver->async_resolve(
        outputs[i].host, std::to_string(outputs[i].port),
        [self = shared_from_this(), i, resolver](beast::error_code ec,
                                                 const udp::resolver::results_type& results) {
            Output& out = self->outputs[i];
            if (!ec && !results.empty()) {
                auto socket = std::make_unique<udp::socket>(*self->ioc);
                const udp::endpoint endpoint = results.begin()->endpoint();
                socket->open(endpoint.protocol(), ec);
                if (!ec) socket->non_blocking(true, ec);
                if (!ec) {
                    out.endpoint = endpoint;
                    out.socket = std::move(socket);
                    spdlog::info("output {} -> {}", out.stats.type, out.stats.target);
                    return;
                }
            }
            const std::string why = ec ? ec.message() : "no address";
            {
                std::lock_guard lock(self->stats_mutex);
                out.stats.last_error = why;
            }
            spdlog::warn("output {} {}: {}; retrying in 5 s", out.stats.type, out.stats.target, why);
            auto timer = std::make_shared<asio::steady_timer>(*self->ioc, 5s);
            timer->async_wait([self, i, timer](beast::error_code te) {
                if (!te) self->resolveOutput(i);
            });
        });
}

void NetworkService::Impl::fitToFdLimit() {
    // The unit's LimitNOFILE bounds every descriptor the process has: connections must leave
    // room for the camera, takes and libraries, or accept() fails (EMFILE) under load.
    rlimit lim{};
    if (::getrlimit(RLIMIT_NOFILE, &lim) == 0 && lim.rlim_cur < lim.rlim_max) {
        lim.rlim_cur = lim.rlim_max;  // a soft limit below the hard one is ours to raise
        ::setrlimit(RLIMIT_NOFILE, &lim);
        ::getrlimit(RLIMIT_NOFILE, &lim);
    }
    max_clients = config.http.max_clients;
    if (lim.rlim_cur != RLIM_INFINITY &&
        static_cast<rlim_t>(max_clients + kReservedFds) > lim.rlim_cur) {
        const int fitted = std::max(4, static_cast<int>(lim.rlim_cur) - kReservedFds);
        spdlog::warn("http: max_clients {} does not fit the file descriptor limit {}: {} clients",
                     max_clients, lim.rlim_cur, fitted);
        max_clients = fitted;
    }
}

void NetworkService::Impl::accept() {
    acceptor->async_accept(asio::make_strand(*ioc), [self = shared_from_this()](beast::error_code ec, tcp::socket socket) {
        self->onAccept(ec, std::move(socket));
    });
}

void NetworkService::Impl::onAccept(beast::error_code ec, tcp::socket socket) {
    if (ec == asio::error::operation_aborted || !running) return;
    if (ec) {
        {
            std::lock_guard lock(stats_mutex);
            ++counters.accept_errors;
        }
        const bool out_of_fds = ec == asio::error::no_descriptors ||
                                ec.value() == ENFILE || ec == asio::error::no_buffer_space ||
                                ec == asio::error::no_memory;
        if (!out_of_fds) {
            accept();  // the client went away between SYN and accept: nothing to wait for
            return;
        }
        // Out of descriptors: trying again at once would spin a core until one is free. The
        // pending clients wait in the listen backlog meanwhile.
        const std::int64_t now = monotonicNowNs();
        if (now - fd_warning_at_ns > 10'000'000'000) {
            fd_warning_at_ns = now;
            spdlog::warn("http: out of file descriptors ({}): new connections wait; raise "
                         "LimitNOFILE or lower http.max_clients ({} now)", ec.message(), max_clients);
        }
        accept_timer = std::make_unique<asio::steady_timer>(*ioc, kAcceptBackoff);
        accept_timer->async_wait([self = shared_from_this()](beast::error_code te) {
            if (!te && self->running) self->accept();
        });
        return;
    }
    beast::error_code ep_ec;
    const auto endpoint = socket.remote_endpoint(ep_ec);
    const std::string address = ep_ec ? std::string("?") : endpoint.address().to_string();
    const auto it = clients_by_address.find(address);
    const int from_address = it == clients_by_address.end() ? 0 : it->second;
    if (connections.load() >= max_clients) {
        refuse(std::move(socket), "too many connections to this box (http.max_clients = " +
                                      std::to_string(max_clients) + ")");
    } else if (from_address >= config.http.max_clients_per_address) {
        refuse(std::move(socket), "too many connections from " + address +
                                      " (http.max_clients_per_address = " +
                                      std::to_string(config.http.max_clients_per_address) + ")");
    } else {
        std::make_shared<HttpSession>(std::move(socket), shared_from_this(),
                                      std::make_unique<ConnectionSlot>(*this, address))
            ->run();
    }
    accept();
}

// A refused connection costs one non-blocking write and a short drain: the 503 is written
// at once, the write side shut, and what the client sends is read away (at most 2 s) so that
// its request arriving after our close does not turn the answer into a reset. Past
// kMaxLingering such sockets, a refusal is an immediate close.
void NetworkService::Impl::refuse(tcp::socket socket, const std::string& why) {
    {
        std::lock_guard lock(stats_mutex);
        ++counters.http_refused;
    }
    const std::string body = dumpSafely(json{{"error", why}});
    const std::string answer =
        "HTTP/1.1 503 Service Unavailable\r\nServer: facebox\r\nContent-Type: application/json\r\n"
        "Retry-After: 2\r\nConnection: close\r\nContent-Length: " +
        std::to_string(body.size()) + "\r\n\r\n" + body;
    beast::error_code ec;
    socket.non_blocking(true, ec);
    (void)::send(socket.native_handle(), answer.data(), answer.size(), MSG_DONTWAIT | MSG_NOSIGNAL);
    socket.shutdown(tcp::socket::shutdown_send, ec);
    if (lingering >= kMaxLingering) {
        socket.close(ec);
        return;
    }
    struct Drain : std::enable_shared_from_this<Drain> {
        Drain(tcp::socket s, NetworkService::Impl& i) : socket(std::move(s)), timer(i.ioc->get_executor()), impl(i) {
            ++impl.lingering;
        }
        ~Drain() { --impl.lingering; }
        void start() {
            timer.expires_after(2s);
            timer.async_wait([self = shared_from_this()](beast::error_code te) {
                if (te) return;
                beast::error_code ec;
                self->socket.close(ec);
            });
            read();
        }
        void read() {
            socket.async_read_some(asio::buffer(buf), [self = shared_from_this()](beast::error_code ec, std::size_t) {
                if (ec) {
                    self->timer.cancel();
                    return;
                }
                self->read();
            });
        }
        tcp::socket socket;
        asio::steady_timer timer;
        NetworkService::Impl& impl;
        std::array<char, 1024> buf{};
    };
    std::make_shared<Drain>(std::move(socket), *this)->start();
}

// ---- per-frame work on the loop -----------------------------------------------------------

void NetworkService::Impl::onFrame() {
    {
        std::lock_guard lock(frame_mutex);
        std::swap(loop_frame, pending_frame);
        frame_posted = false;
    }
    const FrameResult& f = loop_frame;
    // The camera's rate (for Live Link), refreshed once a second: status() copies the whole
    // camera info (its control list included), too much to do for every frame.
    if (f.timestamp_ns - camera_fps_at_ns >= 1'000'000'000 || camera_fps <= 0.0) {
        const double reported = daemon.cameraManager().status().info.fps;
        camera_fps = reported > 0 ? reported : config.camera.fps;
        camera_fps_at_ns = f.timestamp_ns;
    }
    const double fps = camera_fps;
    bool sent = false;
    for (Output& o : outputs) {
        std::uint64_t packets = 0;
        std::uint64_t errors = 0;
        std::string error;
        if (!o.socket || !o.endpoint) {
            ++errors;
            error = "target not resolved yet";
        } else {
            o.encoder->encode(f, fps, o.datagrams);
            for (const auto& d : o.datagrams) {
                beast::error_code ec;
                o.socket->send_to(asio::buffer(d), *o.endpoint, 0, ec);
                if (ec) {
                    ++errors;  // would block (buffer full), unreachable, ...: counted, never waited on
                    error = ec.message();
                } else {
                    ++packets;
                }
            }
            sent = true;
        }
        std::lock_guard lock(stats_mutex);
        o.stats.packets += packets;
        o.stats.errors += errors;
        if (!error.empty()) o.stats.last_error = error;
    }
    // Latency: the capture timestamp is CLOCK_MONOTONIC (kernel V4L2 / libcamera timestamps,
    // and the demo's); measured after the sends, or on arrival here without outputs.
    const double ms = static_cast<double>(monotonicNowNs() - f.timestamp_ns) * 1e-6;
    if (ms >= 0.0 && ms < 10'000.0) {
        std::lock_guard lock(latency_mutex);
        latency.add(ms);
    }
    (void)sent;

    bool any_ws = false;
    for (const auto& w : ws_sessions) any_ws = any_ws || !w.expired();
    if (any_ws) broadcast(std::make_shared<const std::string>(frameMessage(f, config.layout)));
}

void NetworkService::Impl::broadcast(const std::shared_ptr<const std::string>& message) {
    std::erase_if(ws_sessions, [](const std::weak_ptr<WsSession>& w) {
        auto s = w.lock();
        return !s || !s->open();
    });
    std::vector<WebSocketClientStats> clients;
    for (const auto& w : ws_sessions) {
        if (auto s = w.lock()) {
            s->send(message);
            clients.push_back({s->peer(), s->sent(), s->dropped()});
        }
    }
    std::lock_guard lock(stats_mutex);
    counters.clients = std::move(clients);
}

NetStats NetworkService::Impl::snapshotStats() const {
    NetStats s;
    {
        std::lock_guard lock(stats_mutex);
        s = counters;
        for (const Output& o : outputs) s.outputs.push_back(o.stats);
    }
    s.websocket_clients = ws_open.load();
    s.http_connections = connections.load();
    s.max_clients = max_clients;
    {
        std::lock_guard lock(latency_mutex);
        s.latency_p50_ms = latency.percentile(50);
        s.latency_p99_ms = latency.percentile(99);
    }
    s.latency = &latency;
    s.auth_required = !config.http.token.empty();
    return s;
}

// ---- helper threads -------------------------------------------------------------------------

void NetworkService::Impl::pumpLoop() {
    FrameResult frame = Pipeline(config.layout, config.pipeline).makeResult();
    while (running) {
        if (!queue->pop(frame, 200ms)) continue;
        bool post = false;
        {
            std::lock_guard lock(frame_mutex);
            std::swap(pending_frame, frame);  // latest wins: an unsent older one is replaced
            post = !frame_posted;
            frame_posted = true;
        }
        if (post) asio::post(*ioc, [self = shared_from_this()] { self->onFrame(); });
    }
}

void NetworkService::Impl::previewLoop() {
    PreviewRenderer renderer(config.layout, std::max(64, config.http.preview_width));
    std::vector<std::uint8_t> bytes;
    FrameView view;
    FrameResult result = Pipeline(config.layout, config.pipeline).makeResult();
    const int fps = std::clamp(config.http.preview_fps, 1, 60);
    const auto interval = std::chrono::milliseconds(1000 / fps);
    bool wanted = false;
    std::int64_t last_card_ns = 0;
    while (running) {
        const std::int64_t now = monotonicNowNs();
        const bool want = preview_watchers.load() > 0 || now < snapshot_wanted_until_ns.load();
        if (want != wanted) {
            daemon.setPreviewWanted(want, fps);
            wanted = want;
        }
        if (!want) {
            std::this_thread::sleep_for(50ms);
            continue;
        }
        const DaemonStatus s = daemon.status();
        PreviewOverlay overlay;
        overlay.state = s.state;
        overlay.fps = s.fps;
        overlay.recording = s.take.recording;
        if (s.calibration.active) {
            overlay.calibration = "step " + std::to_string(s.calibration.step + 1) + "/" +
                                  std::to_string(s.calibration.steps) + ": " +
                                  (s.calibration.group.empty() ? "rest" : s.calibration.group) +
                                  (s.calibration.capturing ? " - capturing, hold still"
                                   : s.calibration.step == 0 ? " - relax, press REST"
                                                             : " - make the pose, press POSE");
        }
        auto out = std::make_shared<std::vector<std::uint8_t>>();
        bool made = false;
        if (!s.camera.streaming) {
            if (now - last_card_ns > 500'000'000) {  // the card twice a second is plenty
                renderer.renderNoCamera(overlay, *out);
                last_card_ns = now;
                made = true;
            }
        } else if (daemon.takePreview(bytes, view, result)) {
            renderer.render(view, result, overlay, *out);
            made = true;
        }
        if (made && !out->empty()) {  // an encoder failure leaves it empty: keep the last one
            std::lock_guard lock(jpeg_mutex);
            jpeg = std::move(out);
            ++jpeg_seq;
            std::lock_guard slock(stats_mutex);
            ++counters.preview_frames;
        }
        std::this_thread::sleep_for(made ? interval : 10ms);
    }
    daemon.setPreviewWanted(false, fps);
}

// ---- NetworkService ---------------------------------------------------------------------

NetworkService::NetworkService(Daemon& daemon, const Config& config)
    : impl_(std::make_shared<Impl>(daemon, config)) {
    impl_->bind();
    impl_->fitToFdLimit();
    impl_->buildRoutes();
    impl_->openOutputs();
    impl_->queue = daemon.addConsumer("network", 2);
    impl_->pending_frame = Pipeline(config.layout, config.pipeline).makeResult();
    impl_->loop_frame = impl_->pending_frame;
    spdlog::info("http: listening on {} (port {}){}", config.http.listen, impl_->bound_port,
                 config.http.token.empty() ? ", no token: anyone on the network may control the box"
                                           : ", token required for changes");
}

NetworkService::~NetworkService() { stop(); }

void NetworkService::start() {
    if (impl_->running.exchange(true)) return;
    impl_->accept();
    impl_->io_thread = std::thread([impl = impl_] {
        nameThread("fb-net");
        for (;;) {
            try {
                impl->ioc->run();
                break;
            } catch (const std::exception& e) {
                spdlog::error("network loop: {}", e.what());  // keep serving
            }
        }
    });
    impl_->pump_thread = std::thread([impl = impl_] {
        nameThread("fb-net-pump");
        impl->pumpLoop();
    });
    impl_->preview_thread = std::thread([impl = impl_] {
        nameThread("fb-preview");
        impl->previewLoop();
    });
}

void NetworkService::stop() {
    if (!impl_ || !impl_->running.exchange(false)) return;
    impl_->queue->close();
    if (impl_->pump_thread.joinable()) impl_->pump_thread.join();
    if (impl_->preview_thread.joinable()) impl_->preview_thread.join();
    asio::post(*impl_->ioc, [impl = impl_] {
        beast::error_code ec;
        impl->acceptor->close(ec);
    });
    impl_->ioc->stop();
    if (impl_->io_thread.joinable()) impl_->io_thread.join();
    // Sockets of ours go before the io_context whose services they use; then the io_context,
    // destroying the pending handlers and the sessions they own while the rest of Impl lives.
    impl_->acceptor.reset();
    impl_->accept_timer.reset();
    for (Output& o : impl_->outputs) o.socket.reset();
    impl_->ws_sessions.clear();
    impl_->ioc.reset();
}

std::uint16_t NetworkService::port() const { return impl_->bound_port; }

NetStats NetworkService::stats() const { return impl_->snapshotStats(); }

}  // namespace facebox::net
