// The box's name on a stage ([box] name, issue 14), resolved in one place: the configured name,
// or when it is empty the host name. It is the mDNS service name, the Live Link subject and the
// take subject, so the host name is cut to what all three accept.
#pragma once

#include <string>
#include <string_view>

#include "firmware-app/config/config.hpp"

namespace facebox {

// config.box.name when set (the config has checked it: 1-64 printable characters, no '/' or
// '\\'), else hostNameBoxName(gethostname()).
std::string resolveBoxName(const BoxConfig& box);

// A host name as a box name: its first label ("stage-pi.example.org" -> "stage-pi"), every
// character outside [A-Za-z0-9_-] replaced by '-', at most 63 bytes (one DNS label); "facebox"
// when nothing is left.
std::string hostNameBoxName(std::string_view host_name);

}  // namespace facebox
