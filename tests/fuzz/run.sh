#!/usr/bin/env bash
# tests/fuzz/run.sh [SECONDS] [TARGET...]: builds the fuzz preset (clang, libFuzzer, ASan +
# UBSan; only the libraries the targets link) and fuzzes each target for SECONDS (default 20)
# from its seed corpus, with its dictionary. Fails on the first crash, sanitizer report, leak,
# timeout or out-of-memory, leaving the input that did it in build/fuzz/findings/TARGET/.
# New inputs that reach new code go to build/fuzz/corpus/TARGET (kept between runs, never
# into the source tree). See tests/fuzz/README.md. scripts/test.sh runs it with 15.
set -euo pipefail
cd "$(dirname "$0")/../.."
seconds=${1:-20}
shift || true
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(fuzz_config fuzz_profile fuzz_http fuzz_mjpeg fuzz_yuyv)

command -v clang++ >/dev/null || { echo "fuzz: clang++ is missing (scripts/deps.sh --test)" >&2; exit 1; }
export CCACHE_BASEDIR=${CCACHE_BASEDIR:-$PWD}
cmake --preset fuzz >/dev/null
cmake --build --preset fuzz
# The seed corpora and the regression inputs replay first (ctest: -runs=0 over each).
ctest --preset fuzz

export ASAN_OPTIONS=detect_leaks=1:abort_on_error=0:handle_abort=1
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
build=build/fuzz
failed=()
for t in "${targets[@]}"; do
    src=tests/fuzz
    work=$build/corpus/$t
    findings=$build/findings/$t
    mkdir -p "$work" "$findings"
    dict=()
    [ -f "$src/$t.dict" ] && dict=(-dict="$src/$t.dict")
    echo "== $t: ${seconds} s"
    # New inputs go to $work (first dir); the seeds and regressions are read only.
    seeds=("$src/corpus/$t")
    [ -d "$src/regressions/$t" ] && seeds+=("$src/regressions/$t")
    if "$build/tests/fuzz/$t" "${dict[@]}" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 \
        -max_len=65536 -print_final_stats=1 -artifact_prefix="$findings/" \
        "$work" "${seeds[@]}" > "$build/$t.log" 2>&1; then
        grep -E '^(#[0-9]+.*(DONE|pulse)|stat::number_of_executed_units|stat::average_exec_per_sec|stat::peak_rss_mb)' \
            "$build/$t.log" | tail -4
        grep -Eo 'cov: [0-9]+ ft: [0-9]+ corp: [0-9]+/[0-9]+[a-zA-Z]*' "$build/$t.log" | tail -1
    else
        echo "fuzz: $t FAILED: see $build/$t.log; the input is in $findings/" >&2
        grep -E 'ERROR|SUMMARY|==[0-9]+==|invariant|Test unit written' "$build/$t.log" | head -8 >&2
        failed+=("$t")
    fi
done
if [ ${#failed[@]} -gt 0 ]; then
    echo "fuzz: ${#failed[@]} target(s) found a crash: ${failed[*]}" >&2
    exit 1
fi
echo "fuzz: ${#targets[@]} targets, ${seconds} s each, no crash"
