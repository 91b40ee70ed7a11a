// A file-system error with its errno, so callers can tell a full or read-only disk (which the
// operator fixes by making room) from other failures without reading the message.
#pragma once

#include <cerrno>
#include <cstring>
#include <string>

#include "pipeline/error.hpp"

namespace facebox {

class IoError : public Error {
  public:
    // "<what>: <strerror(code)>"
    IoError(const std::string& what, int code)
        : Error(what + ": " + std::strerror(code)), code_(code) {}
    [[nodiscard]] int code() const { return code_; }
    // The disk is full, over quota, or mounted read-only.
    [[nodiscard]] bool noSpace() const {
        return code_ == ENOSPC || code_ == EDQUOT || code_ == EROFS || code_ == EFBIG;
    }

  private:
    int code_;
};

}  // namespace facebox
