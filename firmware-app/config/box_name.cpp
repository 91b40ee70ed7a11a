// The box's name (see box_name.hpp).
#include "firmware-app/config/box_name.hpp"

#include <unistd.h>

#include <climits>

namespace facebox {

std::string hostNameBoxName(std::string_view host_name) {
    const std::string_view label = host_name.substr(0, host_name.find('.'));
    std::string name;
    for (const char c : label) {
        const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') ||
                        (c >= '0' && c <= '9') || c == '-' || c == '_';
        name += ok ? c : '-';
        if (name.size() == 63) break;
    }
    return name.empty() ? "facebox" : name;
}

std::string resolveBoxName(const BoxConfig& box) {
    if (!box.name.empty()) return box.name;
    char host[HOST_NAME_MAX + 1] = {};
    if (::gethostname(host, sizeof host - 1) != 0) host[0] = '\0';
    return hostNameBoxName(host);
}

}  // namespace facebox
