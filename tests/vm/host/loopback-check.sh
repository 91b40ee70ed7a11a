#!/bin/bash
# tests/vm/host/loopback-check.sh RESULTS: after the loopback scenario passed in the guest,
# compares the take it copied to RESULTS/take with the truth in RESULTS/host (compare.py).
# Exit 0 = weights match the synth truth (RMSE < 0.05).
set -euo pipefail
r=$1
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
[ -f "$r/take/weights.csv" ] || { echo "loopback-check: no $r/take/weights.csv"; exit 1; }
loop=$(cat "$r/take/loop_frames" 2>/dev/null || true)
python3 "$here/compare.py" "$r/take/weights.csv" "$r/host/truth.csv" ${loop:+--loop "$loop"} --max-rmse 0.05
