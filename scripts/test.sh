#!/usr/bin/env bash
# One command from a fresh Debian 12 machine to every facebox test: installs what it needs,
# builds the release preset and runs the whole suite with ctest (the VM scenarios included),
# then the same unit and black-box tests again in an AddressSanitizer + UBSan build (the asan
# preset; the VM scenarios stay release-only), then fuzzes the parsers for a short while
# (tests/fuzz/run.sh), then cross-builds the pipeline for aarch64 and
# runs its tests under qemu-aarch64 (the NEON kernels).
#
# The VM scenarios run one at a time on one emulated core (about ten minutes); they start in
# the background as soon as the release build is done and run beside everything else, which
# keeps both cores busy (CI must stay under 40 minutes on a 2-core machine). Their output is
# printed when they end (tail it meanwhile in build/release/vm-tests.log).
# Extra arguments go to the release ctest run (e.g. -R Tracker, -LE vm); with any, the VM
# scenarios are not started beside it, only what the arguments select runs.
set -euo pipefail
cd "$(dirname "$0")/.."
# Each stage prints how long it took.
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

vm_pid=
vm_log=build/release/vm-tests.log
stop_vm() {
  [[ -n "$vm_pid" ]] && kill -- "-$vm_pid" 2>/dev/null || true
}
trap stop_vm EXIT
if [[ $# -eq 0 ]]; then
  # Its own process group, so that a failure elsewhere stops it and its VMs.
  setsid ctest --preset release -L vm >"$vm_log" 2>&1 &
  vm_pid=$!
  ctest --preset release -LE vm
else
  ctest --preset release "$@"
fi
stage "release tests"
cmake --preset asan >/dev/null
cmake --build --preset asan
stage "asan build"
ctest --preset asan -LE vm
stage "asan tests"
# libFuzzer targets (tests/fuzz): a small clang build of the parsers alone, their seed corpora
# and regression inputs replayed, then 15 s of fuzzing each.
tests/fuzz/run.sh 15
stage "fuzzing"
scripts/cross-aarch64.sh
stage "aarch64 cross build and tests"
if [[ -n "$vm_pid" ]]; then
  vm_status=0
  wait "$vm_pid" || vm_status=$?
  vm_pid=
  cat "$vm_log"
  stage "waiting for the VM scenarios"
  [[ $vm_status -eq 0 ]] || { echo "test.sh: VM scenarios failed" >&2; exit "$vm_status"; }
fi
echo "test.sh: all passed in $SECONDS s" >&2
