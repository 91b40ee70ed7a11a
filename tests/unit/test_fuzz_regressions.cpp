// Inputs the fuzz targets (tests/fuzz) found that crashed or misbehaved, checked here in the
// release and asan builds as well (the fuzz preset replays them as files: tests/fuzz/regressions).
#include <gtest/gtest.h>

#include <string>

#include "firmware-app/config.hpp"

namespace facebox {
namespace {

// fuzz_config found two toml++ 3.3 bugs (see tests/fuzz/README.md): a table header whose key
// starts with a character that starts no key (an assert in a debug toml++), and non-ASCII code
// points that reach TOML_UNREACHABLE in its whitespace test (undefined behaviour). The library
// facebox links reports a parse error on each; it must come out as a ConfigError naming the
// file and line, never as anything else.
TEST(FuzzRegressions, MalformedTomlThatTrippedTomlppIsAConfigError) {
    for (const std::string text :
         {std::string("[[[1]]]\n"), std::string("[\0]\n", 4), std::string("a = 1\n[[=\n"),
          std::string("[[[]]\n"), std::string("[&"), std::string("s = \"\"\"\\\n\xc2\xa7\"\"\"\n"),
          std::string("\xcc\xaa"), std::string("[camera]\nwidth = 1\xc3\xa9\n")}) {
        try {
            (void)parseConfig(text, "f.toml");
            ADD_FAILURE() << "accepted: " << text;
        } catch (const ConfigError& e) {
            EXPECT_EQ(std::string(e.what()).rfind("f.toml:", 0), 0U) << e.what();
        }
    }
}

}  // namespace
}  // namespace facebox
