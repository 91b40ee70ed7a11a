#!/bin/bash
# tests/vm/host/ltc-prepare.sh HOSTDIR FACEBOX CACHE: the ltc scenario's LTC as a WAV file in
# HOSTDIR (/results/host/ltc.wav): 20 s of 30 fps LTC from 10:00:00:00, S16 mono at 48 kHz,
# encoded with libltc's encoder by tests/vm/ltc_wav.c (built here with the host's libltc-dev).
set -euo pipefail
[ $# = 3 ] || { echo "usage: $0 HOSTDIR FACEBOX CACHE" >&2; exit 2; }
hostdir=$1 cache=$3
here=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
mkdir -p "$hostdir" "$cache/tools"
tool=$cache/tools/ltc_wav
if [ ! -x "$tool" ] || [ "$here/ltc_wav.c" -nt "$tool" ]; then
    gcc -O2 -Wall -o "$tool" "$here/ltc_wav.c" $(pkg-config --cflags --libs ltc)
fi
"$tool" "$hostdir/ltc.wav" 48000 30 10:00:00:00 20
