// Progress of long offline work on stderr: "replay: 1200/2400 frames (50%), 850 fps".
// Redrawn at most 4 times a second on a terminal (carriage return), once every 10 s
// otherwise (logs stay readable); finish() prints the final line.
#pragma once

#include <chrono>
#include <cstdint>
#include <string>

namespace facebox {

class Progress {
public:
    // total < 0: unknown.
    Progress(std::string label, std::int64_t total, bool enabled = true);
    void update(std::int64_t done);
    void finish(std::int64_t done);

private:
    void print(std::int64_t done, bool final);
    std::string label_;
    std::int64_t total_;
    bool enabled_;
    bool tty_;
    std::chrono::steady_clock::time_point start_, last_;
};

}  // namespace facebox
