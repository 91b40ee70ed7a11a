// host:port parsing (see host_port.hpp).
#include "firmware-app/config/host_port.hpp"

#include <algorithm>

namespace facebox {

std::optional<HostPort> parseHostPort(std::string_view text, const HostPortRules& rules,
                                      std::string& error) {
    std::string_view host = text;
    std::string_view port;
    bool has_port = false;
    if (!text.empty() && text.front() == '[') {
        const auto close = text.find(']');
        if (close == std::string_view::npos) {
            error = "missing ']'";
            return std::nullopt;
        }
        host = text.substr(1, close - 1);
        if (close + 1 < text.size()) {
            if (text[close + 1] != ':') {
                error = "expected ':' after ']'";
                return std::nullopt;
            }
            port = text.substr(close + 2);
            has_port = true;
        }
    } else if (const auto colon = text.rfind(':'); colon != std::string_view::npos) {
        if (text.find(':') != colon) {
            error = "write IPv6 addresses as [addr]:port";
            return std::nullopt;
        }
        host = text.substr(0, colon);
        port = text.substr(colon + 1);
        has_port = true;
    }
    if (host.empty()) {
        error = "no host";
        return std::nullopt;
    }
    if (host.find_first_of(" \t\r\n") != std::string_view::npos) {
        error = "spaces in the host";
        return std::nullopt;
    }
    if (!has_port) {
        if (!rules.default_port) {
            error = "no port (host:port)";
            return std::nullopt;
        }
        return HostPort{std::string(host), *rules.default_port};
    }
    const bool digits = !port.empty() && port.size() <= 5 &&
                        std::all_of(port.begin(), port.end(), [](char c) { return c >= '0' && c <= '9'; });
    long number = -1;
    if (digits) number = std::stol(std::string(port));
    if (number < (rules.allow_port_zero ? 0 : 1) || number > 65535) {
        error = "bad port '" + std::string(port) + "'";
        return std::nullopt;
    }
    return HostPort{std::string(host), static_cast<std::uint16_t>(number)};
}

}  // namespace facebox
