// Where the tests find the Face Cap rig (../shared/data/facecap; FACEBOX_RIG_DIR overrides),
// and REQUIRE_RIG(): a test that needs it skips, naming the path, when it is not there.
// Face Cap by Bannaflak (https://www.bannaflak.com/face-cap).
#pragma once

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <string>

namespace facebox::testing {

inline std::string rigDir() {
    if (const char* d = std::getenv("FACEBOX_RIG_DIR")) return d;
    return FACEBOX_SOURCE_DIR "/../shared/data/facecap";
}

}  // namespace facebox::testing

#define REQUIRE_RIG()                                                                      \
    do {                                                                                   \
        if (!std::filesystem::exists(::facebox::testing::rigDir() + "/rig.bin")) {         \
            GTEST_SKIP() << "no rig at " << ::facebox::testing::rigDir();                  \
        }                                                                                  \
    } while (0)
