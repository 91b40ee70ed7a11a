// Progress lines on stderr for long offline work.
#include "firmware-app/cli/progress.hpp"

#include <cstdio>
#include <unistd.h>

namespace facebox {

Progress::Progress(std::string label, std::int64_t total, bool enabled)
    : label_(std::move(label)),
      total_(total),
      enabled_(enabled),
      tty_(::isatty(STDERR_FILENO) == 1),
      start_(std::chrono::steady_clock::now()),
      last_(start_) {}

void Progress::update(std::int64_t done) {
    if (!enabled_) return;
    const auto now = std::chrono::steady_clock::now();
    const auto interval = tty_ ? std::chrono::milliseconds(250) : std::chrono::milliseconds(10000);
    if (now - last_ < interval) return;
    last_ = now;
    print(done, false);
}

void Progress::finish(std::int64_t done) {
    if (enabled_) print(done, true);
}

void Progress::print(std::int64_t done, bool final) {
    const double secs =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    const double fps = secs > 0.0 ? static_cast<double>(done) / secs : 0.0;
    char line[160];
    if (total_ > 0) {
        std::snprintf(line, sizeof line, "%s: %lld/%lld frames (%.0f%%), %.0f fps", label_.c_str(),
                      static_cast<long long>(done), static_cast<long long>(total_),
                      100.0 * static_cast<double>(done) / static_cast<double>(total_), fps);
    } else {
        std::snprintf(line, sizeof line, "%s: %lld frames, %.0f fps", label_.c_str(),
                      static_cast<long long>(done), fps);
    }
    if (tty_) {
        std::fprintf(stderr, "\r%s\033[K%s", line, final ? "\n" : "");
    } else {
        std::fprintf(stderr, "%s\n", line);
    }
    std::fflush(stderr);
}

}  // namespace facebox
