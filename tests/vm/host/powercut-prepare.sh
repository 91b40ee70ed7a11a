#!/bin/bash
# tests/vm/host/powercut-prepare.sh HOSTDIR FACEBOX CACHE: for the powercut scenario,
#   HOSTDIR/powercut.toml   the daemon's config (the guest's /results/host/powercut.toml)
#   HOSTDIR/disk/           the data disk's first contents (run.sh: mke2fs -d): a first profile,
#                           profiles/seed.json, and profiles/active naming it
# The first profile is calibrated here, offline, from a synthetic session of the same layout
# (as make-session.sh does): 1 s on the host. Without it the daemon's first start in the VM
# would calibrate the demo from its own calibration segment, ~20 s under TCG, and the first
# boot would have to save a live profile before its cut.
set -euo pipefail
[ $# = 3 ] || { echo "usage: $0 HOSTDIR FACEBOX CACHE" >&2; exit 2; }
hostdir=$1 facebox=$2
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
mkdir -p "$hostdir/disk/profiles" "$hostdir/session"
cp "$here/powercut.toml" "$hostdir/powercut.toml"
cd "$hostdir/session"
# The calibration segment's length: synth says it when asked for too few frames.
calib=$("$facebox" synth --config "$here/powercut.toml" --out . --frames 1 -q 2>&1 |
        sed -n 's/.*at least \([0-9][0-9]*\) frames.*/\1/p') || true
[ -n "$calib" ] || { echo "powercut-prepare: cannot tell the calibration segment's length" >&2; exit 1; }
"$facebox" synth --config "$here/powercut.toml" --out . --frames "$calib" -q >/dev/null
# shellcheck disable=SC2046  # calibration.txt holds the options
"$facebox" calibrate --config "$here/powercut.toml" --input "yuyv:frames.yuyv@640x360" \
    $(cat calibration.txt) --name seed --out "$hostdir/disk/profiles/seed.json" -q >/dev/null
echo seed.json > "$hostdir/disk/profiles/active"
cd / && rm -rf "$hostdir/session"
