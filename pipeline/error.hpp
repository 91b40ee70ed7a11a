// The one exception type facebox throws for bad input at start-up (config, profile, source,
// command line values). main() catches it and prints its message as one line; exit code 1.
// Per-frame paths never throw: they return typed results.
#pragma once

#include <stdexcept>
#include <string>

namespace facebox {

class Error : public std::runtime_error {
public:
    explicit Error(const std::string& what) : std::runtime_error(what) {}
};

}  // namespace facebox
