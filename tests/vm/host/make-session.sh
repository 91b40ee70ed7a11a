#!/bin/bash
# tests/vm/host/make-session.sh OUT FACEBOX CONFIG LOOP_FRAMES
# (CONFIG "-": the binary's built-in default layout)
#
# A synthetic session for a VM scenario, made ON THE HOST (rendering under emulation is far too
# slow): `facebox synth --config CONFIG` (calibration segment + LOOP_FRAMES of performance),
# `facebox calibrate` with its calibration.txt ranges, then the performance cut out for the
# guest's frame feeder. OUT gets:
#   loop.yuyv      the LOOP_FRAMES performance frames (raw YUYV, what tests/vm/feeder.c plays)
#   truth.csv      their true weights, frame column renumbered 0..LOOP_FRAMES-1
#   facebox.toml   the config the session was rendered for (synth's copy)
#   profile.json   the offline calibration of the session
#   session.json   synth's description (size, schedule)
#   stamp          what it was made from; a matching stamp means OUT is up to date
# Progress on stderr.
set -euo pipefail
[ $# = 4 ] || { echo "usage: $0 OUT FACEBOX CONFIG LOOP_FRAMES" >&2; exit 2; }
out=$1 facebox=$2 config=$3 loop=$4
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
log() { echo "make-session: $*" >&2; }
cfgarg=()
[ "$config" = - ] || cfgarg=(--config "$config")
stamp=$( { sha256sum "$facebox" "$0" ${cfgarg[1]:+"${cfgarg[1]}"} | cut -d' ' -f1; echo "$loop"; } | sha256sum | cut -c1-16)
if [ -f "$out/stamp" ] && [ "$(cat "$out/stamp")" = "$stamp" ] && [ -f "$out/loop.yuyv" ]; then
    log "$out up to date"
    exit 0
fi
t0=$SECONDS
rm -rf "$out"
mkdir -p "$out/synth"
out=$(cd "$out" && pwd)
# The calibration segment's length: synth says it when asked for too few frames.
calib=$("$facebox" synth "${cfgarg[@]}" --out "$out/synth" --frames 1 -q 2>&1 |
        sed -n 's/.*at least \([0-9][0-9]*\) frames.*/\1/p') || true
[ -n "$calib" ] || { log "cannot tell the calibration segment's length from facebox synth"; exit 1; }
"$facebox" synth "${cfgarg[@]}" --out "$out/synth" --frames $((calib + loop)) -q >&2
start=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["schedule"]["performance_start"])' "$out/synth/session.json")
read -r w h < <(python3 -c 'import json,sys; o=json.load(open(sys.argv[1]))["options"]; print(o["width"], o["height"])' "$out/synth/session.json")
[ "$start" = "$calib" ] || { log "performance starts at $start, expected $calib"; exit 1; }
(cd "$out/synth" && "$facebox" calibrate --config facebox.toml --input "yuyv:frames.yuyv@${w}x${h}" \
    $(cat calibration.txt) --out "$out/profile.json") >&2
dd if="$out/synth/frames.yuyv" of="$out/loop.yuyv" bs=$((w * h * 2)) skip="$start" count="$loop" status=none
python3 - "$out/synth/truth_weights.csv" "$out/truth.csv" "$start" "$loop" <<'PY'
import csv, sys
src, dst, start, n = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
rows = list(csv.reader(open(src)))
with open(dst, "w", newline="") as f:
    w = csv.writer(f)
    w.writerow(rows[0])
    for r in rows[1:]:
        k = int(r[0]) - start
        if 0 <= k < n:
            w.writerow([k] + r[1:])
PY
cp "$out/synth/facebox.toml" "$out/synth/session.json" "$out/"
rm -rf "$out/synth"
echo "$stamp" > "$out/stamp"
log "session ${w}x${h}, $loop loop frames from $start, made in $((SECONDS - t0)) s in $out"
