// The HTTP server: accept under caps, sessions, refusals (see http_server.hpp).
#include "firmware-app/net/http_server.hpp"

#include <spdlog/spdlog.h>
#include <sys/resource.h>
#include <sys/socket.h>

#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <array>
#include <atomic>
#include <mutex>
#include <optional>

#include "firmware-app/config/host_port.hpp"
#include "firmware-app/net/connections.hpp"
#include "hal/clock.hpp"
#include "pipeline/error.hpp"

namespace facebox::net {

namespace asio = boost::asio;
namespace beast = boost::beast;
using tcp = asio::ip::tcp;
using namespace std::chrono_literals;

namespace {

constexpr std::size_t kBodyLimit = 64 * 1024;
constexpr std::size_t kHeaderLimit = 8 * 1024;
constexpr auto kRequestTimeout = 10s;
constexpr const char* kServer = "facebox";
// File descriptors kept free of connections for the camera, takes, profiles and libraries.
constexpr int kReservedFds = 64;
// Refused connections still draining their request before the close (so the 503 reaches the
// client instead of a reset); past this many they are closed at once.
constexpr int kMaxLingering = 64;
constexpr auto kAcceptBackoff = 100ms;

}  // namespace

struct HttpServer::Impl : std::enable_shared_from_this<HttpServer::Impl> {
    Impl(asio::io_context& i, const Config& c, const Router& r, StreamHub& s)
        : ioc(i), config(c), router(r), streams(s), acceptor(i), accept_timer(i) {}

    asio::io_context& ioc;
    const Config& config;
    const Router& router;
    StreamHub& streams;
    tcp::acceptor acceptor;
    asio::steady_timer accept_timer;
    std::uint16_t bound_port = 0;
    int max_clients = 0;
    std::shared_ptr<ConnectionTable> connections = std::make_shared<ConnectionTable>();
    int lingering = 0;
    std::int64_t fd_warning_at_ns = 0;
    bool running = false;

    mutable std::mutex stats_mutex;
    HttpStats counters;

    void bind();
    void fitToFdLimit();
    void accept();
    void onAccept(beast::error_code ec, tcp::socket socket);
    void refuse(tcp::socket socket, const std::string& why);
    void counted(http::status status) {
        std::lock_guard lock(stats_mutex);
        ++counters.requests;
        if (static_cast<int>(status) >= 400) ++counters.errors;
    }
};

namespace {

class HttpSession : public std::enable_shared_from_this<HttpSession> {
  public:
    HttpSession(tcp::socket&& socket, std::shared_ptr<HttpServer::Impl> server,
                std::unique_ptr<ConnectionSlot> slot)
        : stream_(std::move(socket)), server_(std::move(server)), slot_(std::move(slot)) {}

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
            send(errorResponse(status, message));
            return;
        }
        request_ = parser_->release();
        keep_alive_ = request_.keep_alive();
        version_ = request_.version();
        // The router answers on this loop, now or later (a command's answer is posted back).
        server_->router.handle(request_, [self = shared_from_this()](Response r) {
            self->onAnswer(std::move(r));
        });
    }

    void onAnswer(Response r) {
        switch (r.upgrade) {
            case Upgrade::WebSocket:
                server_->counted(http::status::switching_protocols);
                server_->streams.addWebSocket(std::move(stream_), std::move(request_), std::move(slot_));
                return;
            case Upgrade::Mjpeg:
                server_->counted(http::status::ok);
                server_->streams.addMjpeg(std::move(stream_), std::move(slot_));
                return;
            case Upgrade::None:
                send(std::move(r));
                return;
        }
    }

    void send(Response r) {
        server_->counted(r.status);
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
                    std::make_tuple(r.status, version_));
                res->set(http::field::content_type, r.content_type);
                decorate(*res);
                res->prepare_payload();
                write(res);
                return;
            }
            r = errorResponse(http::status::not_found, "no such file");
        }
        auto res = std::make_shared<http::response<http::string_body>>(r.status, version_);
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
    Request request_;
    std::shared_ptr<HttpServer::Impl> server_;
    std::unique_ptr<ConnectionSlot> slot_;
    bool keep_alive_ = false;
    unsigned version_ = 11;
};

// A refused connection still draining what its client sends (at most 2 s).
struct Drain : std::enable_shared_from_this<Drain> {
    Drain(tcp::socket s, std::shared_ptr<HttpServer::Impl> i)
        : socket(std::move(s)), timer(i->ioc), server(std::move(i)) {
        ++server->lingering;
    }
    ~Drain() { --server->lingering; }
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
    std::shared_ptr<HttpServer::Impl> server;
    std::array<char, 1024> buf{};
};

}  // namespace

void HttpServer::Impl::bind() {
    std::string error;
    const auto hp = parseHostPort(config.http.listen, HostPortRules{8080, true}, error);
    if (!hp) throw Error("http.listen '" + config.http.listen + "': " + error);
    beast::error_code ec;
    const auto address = asio::ip::make_address(hp->host == "*" ? "0.0.0.0" : hp->host, ec);
    if (ec) throw Error("http.listen '" + config.http.listen + "': not an IP address");
    const tcp::endpoint endpoint(address, hp->port);
    acceptor.open(endpoint.protocol(), ec);
    if (!ec) acceptor.set_option(asio::socket_base::reuse_address(true), ec);
    if (!ec) acceptor.bind(endpoint, ec);
    if (!ec) acceptor.listen(asio::socket_base::max_listen_connections, ec);
    if (ec) throw Error("http.listen " + config.http.listen + ": " + ec.message());
    bound_port = acceptor.local_endpoint().port();
}

void HttpServer::Impl::fitToFdLimit() {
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

void HttpServer::Impl::accept() {
    acceptor.async_accept([self = shared_from_this()](beast::error_code ec, tcp::socket socket) {
        self->onAccept(ec, std::move(socket));
    });
}

void HttpServer::Impl::onAccept(beast::error_code ec, tcp::socket socket) {
    if (ec == asio::error::operation_aborted || !running) return;
    if (ec) {
        {
            std::lock_guard lock(stats_mutex);
            ++counters.accept_errors;
        }
        const bool out_of_fds = ec == asio::error::no_descriptors || ec.value() == ENFILE ||
                                ec == asio::error::no_buffer_space || ec == asio::error::no_memory;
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
        accept_timer.expires_after(kAcceptBackoff);
        accept_timer.async_wait([self = shared_from_this()](beast::error_code te) {
            if (!te && self->running) self->accept();
        });
        return;
    }
    beast::error_code ep_ec;
    const auto endpoint = socket.remote_endpoint(ep_ec);
    const std::string address = ep_ec ? std::string("?") : endpoint.address().to_string();
    if (connections->total() >= max_clients) {
        refuse(std::move(socket), "too many connections to this box (http.max_clients = " +
                                      std::to_string(max_clients) + ")");
    } else if (connections->from(address) >= config.http.max_clients_per_address) {
        refuse(std::move(socket), "too many connections from " + address +
                                      " (http.max_clients_per_address = " +
                                      std::to_string(config.http.max_clients_per_address) + ")");
    } else {
        std::make_shared<HttpSession>(std::move(socket), shared_from_this(),
                                      std::make_unique<ConnectionSlot>(connections, address))
            ->run();
    }
    accept();
}

// A refused connection costs one non-blocking write and a short drain: the 503 is written
// at once, the write side shut, and what the client sends is read away so that its request
// arriving after our close does not turn the answer into a reset. Past kMaxLingering such
// sockets, a refusal is an immediate close.
void HttpServer::Impl::refuse(tcp::socket socket, const std::string& why) {
    {
        std::lock_guard lock(stats_mutex);
        ++counters.refused;
    }
    const std::string body = dumpSafely(nlohmann::json{{"error", why}});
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
    std::make_shared<Drain>(std::move(socket), shared_from_this())->start();
}

HttpServer::HttpServer(asio::io_context& ioc, const Config& config, const Router& router,
                       StreamHub& streams)
    : impl_(std::make_shared<Impl>(ioc, config, router, streams)) {
    impl_->bind();
    impl_->fitToFdLimit();
}

HttpServer::~HttpServer() = default;

void HttpServer::start() {
    impl_->running = true;
    impl_->accept();
}

void HttpServer::stop() {
    impl_->running = false;
    beast::error_code ec;
    impl_->acceptor.close(ec);
    impl_->accept_timer.cancel();
}

std::uint16_t HttpServer::port() const { return impl_->bound_port; }

HttpStats HttpServer::stats() const {
    HttpStats s;
    {
        std::lock_guard lock(impl_->stats_mutex);
        s = impl_->counters;
    }
    s.connections = impl_->connections->total();
    s.max_clients = impl_->max_clients;
    return s;
}

}  // namespace facebox::net
