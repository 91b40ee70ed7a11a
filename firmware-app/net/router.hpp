// The HTTP API's routing (docs/API.md) without sockets: a request goes in, a Response comes
// out, now or later (a command is answered by the daemon between frames). One table holds
// every route, the /api/stream WebSocket and /preview.mjpeg included, and one rule decides who
// may use it: reading is open to anyone who can reach the box; a route that changes something
// needs `Authorization: Bearer <http.token>` when a token is set. A stream route answers with
// an Upgrade, and the HTTP server (net/http_server.hpp) hands the connection to that stream.
// Nothing a request holds can make handle() throw: an unexpected error is a short 500 of ours,
// logged. The HTTP fuzz target (tests/fuzz) drives this class directly.
#pragma once

#include <boost/beast/http.hpp>
#include <nlohmann/json.hpp>

#include <functional>
#include <regex>
#include <string>
#include <utility>
#include <vector>

#include "firmware-app/daemon/command_result.hpp"

namespace facebox::net {

namespace http = boost::beast::http;
using Request = http::request<http::string_body>;

enum class Upgrade { None, WebSocket, Mjpeg };

struct Response {
    http::status status = http::status::ok;
    std::string content_type = "application/json";
    std::string body;
    std::string file;  // when set: serve this file (body ignored)
    std::vector<std::pair<std::string, std::string>> headers;
    Upgrade upgrade = Upgrade::None;  // the connection becomes this stream (status ignored)
};
// Called once with the answer, on the network loop's thread.
using Reply = std::function<void(Response)>;

enum class Access {
    Read,    // anyone who can reach the box
    Change,  // with the token, when http.token is set
};

// JSON answers; strings with bytes that are not UTF-8 (a path, a take id a client sent) are
// replaced by U+FFFD instead of throwing.
Response jsonResponse(const nlohmann::json& j, http::status status = http::status::ok);
Response jsonResponse(const nlohmann::ordered_json& j, http::status status = http::status::ok);
Response errorResponse(http::status status, const std::string& message);
// The status code for a command that was not done.
http::status httpStatus(CommandError error);
// {"error": message} with the status of the command's error kind.
Response commandErrorResponse(const CommandResult& result);
template <class Json>
std::string dumpSafely(const Json& j) {
    return j.dump(-1, ' ', false, Json::error_handler_t::replace);
}

class Router {
  public:
    using Handler = std::function<void(const Request&, const std::smatch&, Reply)>;

    // `token`: http.token ("" = changes need no token).
    explicit Router(std::string token) : token_(std::move(token)) {}

    // `pattern` is matched against the whole path (without the query).
    void add(http::verb method, const std::string& pattern, Access access, Handler handler);
    // Static files, for a GET or HEAD no route matched (the embedded status page).
    void setFallback(std::function<bool(const std::string& path, Response& out)> fallback) {
        fallback_ = std::move(fallback);
    }

    // Routes the request; `reply` gets the answer exactly once. Never throws.
    void handle(const Request& request, Reply reply) const;

  private:
    struct Route {
        http::verb method;
        std::regex pattern;
        Access access;
        Handler handler;
    };
    void route(const Request& request, Reply& reply) const;
    [[nodiscard]] bool authorised(const Request& request) const;

    std::string token_;
    std::vector<Route> routes_;
    std::function<bool(const std::string&, Response&)> fallback_;
};

// Constant-time comparison of a presented token with the configured one.
bool tokenMatches(std::string_view presented, std::string_view expected);

}  // namespace facebox::net
