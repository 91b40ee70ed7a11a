// Force-included into facebox_config in the fuzz build (firmware-app/CMakeLists.txt): toml++'s
// internal asserts are off, as in the Debian library the product links (built with NDEBUG by
// GCC, where TOML_ASSERT and TOML_ASSUME are both no-ops). See tests/fuzz/README.md.
#pragma once
#define TOML_ASSERT(expr) static_assert(true)
