#!/usr/bin/env bash
# Cross-builds pipeline/ and its tests for aarch64 (the Raspberry Pi's architecture) and runs
# them under qemu-aarch64 through ctest, so the NEON kernel is tested on any x86 machine.
# Installs what it needs from Debian (as root or through sudo), configures build/aarch64 with
# cmake/aarch64-linux-gnu.cmake and -DFACEBOX_PIPELINE_ONLY=ON, builds the pipeline and its
# tests (pipeline_tests and any other binary pipeline-only mode defines), runs them, and
# prints the chroma kernel the tests ran. Exits non-zero on any failure.
# Usage: scripts/cross-aarch64.sh [extra ctest arguments]
set -euo pipefail
cd "$(dirname "$0")/.."

scripts/deps.sh --test  # crossbuild-essential-arm64, qemu-user, googletest sources

build=build/aarch64
sysroot=/usr/aarch64-linux-gnu
cmake -S . -B "$build" -G Ninja \
  -DCMAKE_TOOLCHAIN_FILE="$PWD/cmake/aarch64-linux-gnu.cmake" \
  -DFACEBOX_PIPELINE_ONLY=ON -DCMAKE_BUILD_TYPE=Release >/dev/null
# Everything FACEBOX_PIPELINE_ONLY defines: the pipeline and each of its test binaries
# (pipeline_tests and any other), so ctest finds no test whose binary was not built.
cmake --build "$build"

# The tests must see the kernel this CPU picks by itself, not one forced for a benchmark.
unset FACEBOX_KERNEL
ctest --test-dir "$build" --output-on-failure -j "$(nproc)" --timeout 600 "$@"

# Which chroma kernel ran (the test itself fails if it is the scalar one on aarch64).
kernel=$(qemu-aarch64 -L "$sysroot" "$build/tests/pipeline_tests" \
           --gtest_filter=ChromaSimd.ReportsActiveKernel | sed -n 's/^chroma kernel: //p')
[[ -n "$kernel" ]] || { echo "cross-aarch64: no chroma kernel reported" >&2; exit 1; }
echo "cross-aarch64: pipeline tests passed under qemu-aarch64, chroma kernel: $kernel"
