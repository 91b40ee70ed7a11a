// libFuzzer target: facebox.toml text -> Config (firmware-app/config/config*.cpp, toml++ compiled
// in). Any input may be rejected, but only with a facebox::Error (a ConfigError naming a
// line); anything else escaping, a crash or a sanitizer report is a bug. An accepted config is
// also summarised (check-config's output), which walks the whole layout.
#include <cstddef>
#include <cstdint>
#include <string>

#include "firmware-app/config/config.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    const std::string text(reinterpret_cast<const char*>(data), size);
    try {
        const facebox::Config config = facebox::parseConfig(text, "fuzz.toml");
        const std::string summary = facebox::configSummary(config);
        if (summary.empty()) __builtin_trap();
    } catch (const facebox::Error&) {
        // rejected with a message: fine
    }
    return 0;
}
