// Whether this test build runs under AddressSanitizer (the asan preset). The few tests that
// render minutes of footage run in the release build only: under the sanitizer they take
// minutes each, and what they measure (figures, not memory errors) is the same; the renderers
// and the pipeline they drive are covered under the sanitizer by the shorter tests.
#pragma once

namespace facebox::testing {

#if defined(__SANITIZE_ADDRESS__)
inline constexpr bool kSanitized = true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
inline constexpr bool kSanitized = true;
#else
inline constexpr bool kSanitized = false;
#endif
#else
inline constexpr bool kSanitized = false;
#endif

}  // namespace facebox::testing

#define FACEBOX_SKIP_UNDER_SANITIZER()                                                 \
    do {                                                                               \
        if (::facebox::testing::kSanitized) {                                          \
            GTEST_SKIP() << "minutes of footage: release build only (sanitizers.hpp)"; \
        }                                                                              \
    } while (0)
