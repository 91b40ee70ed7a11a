#!/usr/bin/env bash
# One command from a fresh Debian 12 machine to every facebox test: installs what it needs,
# builds the release preset and runs the whole suite with ctest (the VM scenarios included),
# then the same unit and black-box tests again in an AddressSanitizer + UBSan build (the asan
# preset; the VM scenarios stay release-only), then cross-builds the pipeline for aarch64 and
# runs its tests under qemu-aarch64 (the NEON kernels).
# Extra arguments go to the release ctest run (e.g. -R Tracker, -LE vm).
set -euo pipefail
cd "$(dirname "$0")/.."
# Each stage prints how long it took (CI must stay under 40 minutes on a 2-core machine).
stage_start=$SECONDS
stage() {
  echo "test.sh: $1 took $((SECONDS - stage_start)) s (total $SECONDS s)" >&2
  stage_start=$SECONDS
}
scripts/deps.sh --test
stage "installing dependencies"
# Compiler results are shared between clones in different folders (CI clones afresh each time).
export CCACHE_BASEDIR=$PWD
cmake --preset release >/dev/null
cmake --build --preset release
stage "release build"
ctest --preset release "$@"
stage "release tests"
cmake --preset asan >/dev/null
cmake --build --preset asan
stage "asan build"
ctest --preset asan -LE vm
stage "asan tests"
scripts/cross-aarch64.sh
stage "aarch64 cross build and tests"
