# Toolchain file: cross-build for 64-bit Arm Linux (Raspberry Pi 4/5) with Debian's
# crossbuild-essential-arm64, and run the results under qemu-user, so that ctest and
# gtest_discover_tests work in the build tree. Meant for -DFACEBOX_PIPELINE_ONLY=ON
# (scripts/cross-aarch64.sh); the app's dependencies are not installed for arm64.
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)

set(CMAKE_C_COMPILER aarch64-linux-gnu-gcc)
set(CMAKE_CXX_COMPILER aarch64-linux-gnu-g++)

# Target libraries and headers come from the cross sysroot only (never the host's x86 ones)...
set(CMAKE_FIND_ROOT_PATH /usr/aarch64-linux-gnu)
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE ONLY)
# ...except Eigen, which is header-only and so the same for every architecture: use the
# host's package by its config directory rather than opening all host packages (BOTH).
set(Eigen3_DIR /usr/share/eigen3/cmake CACHE PATH "Eigen3Config.cmake (header-only, host copy)")

# -L: where qemu finds the aarch64 dynamic loader and libraries.
set(CMAKE_CROSSCOMPILING_EMULATOR qemu-aarch64 -L /usr/aarch64-linux-gnu)
