#!/usr/bin/env bash
# One command from a fresh Debian 12 machine to every facebox test: installs what it needs,
# builds the release preset and runs the whole suite with ctest, then cross-builds the
# pipeline for aarch64 and runs its tests under qemu-aarch64 (the NEON kernels).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/deps.sh --test
cmake --preset release >/dev/null
cmake --build --preset release
ctest --preset release "$@"
scripts/cross-aarch64.sh
