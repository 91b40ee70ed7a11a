// "host:port" as the config and the network both read it, in one place: http.listen, every
// [[output]] target and the network's own resolving go through parseHostPort().
//   "192.168.1.20:39539"   host and port
//   "[fe80::1]:9000"       IPv6 in brackets (an unbracketed colon would be ambiguous)
//   "render-pc"            host only: the default port, where the caller allows one
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

namespace facebox {

struct HostPort {
    std::string host;  // without the brackets of an IPv6 address
    std::uint16_t port = 0;
};

struct HostPortRules {
    std::optional<std::uint16_t> default_port;  // when set, the port may be left out
    bool allow_port_zero = false;               // "any free port" (http.listen in tests)
};

// The parsed address, or nullopt with `error` saying what is wrong ("missing ']'", "bad port
// '99999'", ...).
std::optional<HostPort> parseHostPort(std::string_view text, const HostPortRules& rules,
                                      std::string& error);

}  // namespace facebox
