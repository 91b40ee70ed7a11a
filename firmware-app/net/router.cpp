// HTTP routing and the one access rule (see router.hpp).
#include "firmware-app/net/router.hpp"

#include <spdlog/spdlog.h>

#include <memory>

namespace facebox::net {

Response jsonResponse(const nlohmann::json& j, http::status status) {
    Response r;
    r.status = status;
    r.body = dumpSafely(j);
    return r;
}

Response jsonResponse(const nlohmann::ordered_json& j, http::status status) {
    Response r;
    r.status = status;
    r.body = dumpSafely(j);
    return r;
}

Response errorResponse(http::status status, const std::string& message) {
    return jsonResponse(nlohmann::json{{"error", message}}, status);
}

http::status httpStatus(CommandError error) {
    switch (error) {
        case CommandError::None: return http::status::ok;
        case CommandError::Refused: return http::status::conflict;
        case CommandError::Invalid: return http::status::bad_request;
        case CommandError::NotFound: return http::status::not_found;
        case CommandError::NoSpace: return http::status::insufficient_storage;
        case CommandError::Unavailable: return http::status::service_unavailable;
        case CommandError::Internal: return http::status::internal_server_error;
    }
    return http::status::internal_server_error;
}

Response commandErrorResponse(const CommandResult& result) {
    return errorResponse(httpStatus(result.error), result.message);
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

void Router::add(http::verb method, const std::string& pattern, Access access, Handler handler) {
    routes_.push_back({method, std::regex(pattern), access, std::move(handler)});
}

bool Router::authorised(const Request& request) const {
    if (token_.empty()) return true;
    const auto field = request[http::field::authorization];
    const std::string_view auth(field.data(), field.size());
    constexpr std::string_view kBearer = "Bearer ";
    return auth.substr(0, kBearer.size()) == kBearer &&
           tokenMatches(auth.substr(kBearer.size()), token_);
}

void Router::handle(const Request& request, Reply reply) const {
    // A handler may reply after it threw (or reply, then throw): the answer goes out once.
    auto answered = std::make_shared<bool>(false);
    Reply once = [answered, reply = std::move(reply)](Response r) {
        if (*answered) return;
        *answered = true;
        reply(std::move(r));
    };
    try {
        route(request, once);
    } catch (const std::exception& e) {
        spdlog::error("http: internal error on {}: {}", dumpSafely(nlohmann::json(std::string(request.target()))),
                      e.what());
        once(errorResponse(http::status::internal_server_error, "internal error"));
    }
}

void Router::route(const Request& request, Reply& reply) const {
    const std::string target(request.target());
    const std::string path = target.substr(0, target.find('?'));
    bool path_known = false;
    for (const Route& r : routes_) {
        std::smatch m;
        if (!std::regex_match(path, m, r.pattern)) continue;
        path_known = true;
        if (r.method != request.method()) continue;
        if (r.access == Access::Change && !authorised(request)) {
            Response denied = errorResponse(http::status::unauthorized,
                                            "this box needs a token: Authorization: Bearer <http.token>");
            denied.headers.emplace_back("WWW-Authenticate", "Bearer realm=\"facebox\"");
            reply(std::move(denied));
            return;
        }
        r.handler(request, m, reply);
        return;
    }
    if (path_known) {
        reply(errorResponse(http::status::method_not_allowed,
                            std::string(request.method_string()) + " is not allowed on " + path));
        return;
    }
    if (fallback_ && (request.method() == http::verb::get || request.method() == http::verb::head)) {
        Response r;
        if (fallback_(path, r)) {
            reply(std::move(r));
            return;
        }
    }
    reply(errorResponse(http::status::not_found, "no such page: " + path));
}

}  // namespace facebox::net
