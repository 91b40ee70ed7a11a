#!/usr/bin/env bash
# One command from a fresh Debian 12 machine to every facebox test: installs what it needs,
# builds the release preset and runs the whole suite with ctest (the VM scenarios included),
# then the same unit and black-box tests again in an AddressSanitizer + UBSan build (the asan
# preset; the VM scenarios stay release-only), then fuzzes the parsers for a short while
# (tests/fuzz/run.sh), then cross-builds the pipeline for aarch64 and
# runs its tests under qemu-aarch64 (the NEON kernels).
# Extra arguments go to the release ctest run (e.g. -R Tracker, -LE vm).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/deps.sh --test
# Compiler results are shared between clones in different folders (CI clones afresh each time).
export CCACHE_BASEDIR=$PWD
cmake --preset release >/dev/null
cmake --build --preset release
ctest --preset release "$@"
cmake --preset asan >/dev/null
cmake --build --preset asan
ctest --preset asan -LE vm
# libFuzzer targets (tests/fuzz): a small clang build of the parsers alone, their seed corpora
# and regression inputs replayed, then 15 s of fuzzing each.
tests/fuzz/run.sh 15
scripts/cross-aarch64.sh
