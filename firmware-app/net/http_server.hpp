// The box's HTTP server (Boost.Beast on the network loop): accepts connections under the caps
// (http.max_clients in all, http.max_clients_per_address from one address; the rest get an
// immediate 503), reads requests with size and time limits (headers 8 KiB, body 64 KiB, 10 s),
// hands each to the Router and writes its answer; an Upgrade answer hands the connection to
// the StreamHub. Out of file descriptors (EMFILE), accepting pauses 100 ms at a time instead of
// spinning; pending clients wait in the listen backlog. Loop thread only, but for stats().
#pragma once

#include <boost/asio/io_context.hpp>

#include <cstdint>
#include <memory>
#include <string>

#include "firmware-app/config/config.hpp"
#include "firmware-app/net/router.hpp"
#include "firmware-app/net/streams.hpp"

namespace facebox::net {

struct HttpStats {
    std::uint64_t requests = 0;
    std::uint64_t errors = 0;  // 4xx and 5xx answers
    int connections = 0;
    int max_clients = 0;
    std::uint64_t refused = 0;
    std::uint64_t accept_errors = 0;
};

class HttpServer {
  public:
    // Binds http.listen (throws facebox::Error naming the address when it cannot) and fits
    // http.max_clients under the file descriptor limit.
    HttpServer(boost::asio::io_context& ioc, const Config& config, const Router& router,
               StreamHub& streams);
    ~HttpServer();
    HttpServer(const HttpServer&) = delete;
    HttpServer& operator=(const HttpServer&) = delete;

    void start();  // accepting, on the loop
    void stop();   // on the loop: no more accepts

    [[nodiscard]] std::uint16_t port() const;
    [[nodiscard]] HttpStats stats() const;  // any thread

    struct Impl;

  private:
    std::shared_ptr<Impl> impl_;
};

}  // namespace facebox::net
