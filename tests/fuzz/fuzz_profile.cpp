// libFuzzer target: profile JSON text -> Profile (firmware-app/storage/profile_io.cpp,
// profileFromJson: what loadProfile does after reading the file). Rejections must be
// facebox::Error; an accepted profile must write back to JSON that reads again to the same
// JSON (the round trip saveProfile and loadProfile rely on).
#include <cstddef>
#include <cstdint>
#include <string>

#include "firmware-app/storage/profile_io.hpp"
#include "pipeline/error.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    const std::string text(reinterpret_cast<const char*>(data), size);
    facebox::Profile profile;
    try {
        profile = facebox::profileFromJson(text, "fuzz.json");
    } catch (const facebox::Error&) {
        return 0;  // rejected with a message: fine
    }
    const std::string once = facebox::profileToJson(profile);
    const std::string twice = facebox::profileToJson(facebox::profileFromJson(once, "again.json"));
    if (once != twice) __builtin_trap();
    return 0;
}
