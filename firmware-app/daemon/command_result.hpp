// What a command to the box (a calibration step, starting or stopping a take, activating a
// profile) came to: done, or not done for a reason of a kind the caller can act on, with a
// message for people. The HTTP API turns the kind into a status code (net/router.hpp), the
// buttons log the message; nobody matches message text.
#pragma once

#include <functional>
#include <string>
#include <string_view>
#include <utility>

namespace facebox {

enum class CommandError {
    None,         // done
    Refused,      // not in the box's current state (POSE before REST, not recording, ...)
    Invalid,      // the request itself is wrong (a bad name)
    NotFound,     // no such profile or take
    NoSpace,      // the recording disk is full, nearly full or read-only
    Unavailable,  // the daemon is stopping
    Internal,     // anything else (an I/O error, a bug): the message says what
};

std::string_view commandErrorName(CommandError error);

struct CommandResult {
    CommandError error = CommandError::None;
    std::string message;

    static CommandResult done() { return {}; }
    static CommandResult failed(CommandError error, std::string message) {
        return {error, std::move(message)};
    }
    [[nodiscard]] bool ok() const { return error == CommandError::None; }
};

// Called once with the result, on whichever thread answered the command (the pipeline, take
// or control thread): keep it short and never block in it.
using CommandDone = std::function<void(const CommandResult&)>;

}  // namespace facebox
