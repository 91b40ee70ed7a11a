#!/bin/bash
# tests/vm/host/powercut-check.sh RESULTS: after the powercut scenario passed in the guest, the
# data disk (results/disk.img, unmounted by the last boot's /init) must be a clean ext4 file
# system after its ten power cuts: e2fsck -fn, forced, read-only.
set -uo pipefail
results=$1
img=$results/disk.img
[ -f "$img" ] || { echo "powercut-check: no $img"; exit 1; }
command -v e2fsck >/dev/null || { echo "powercut-check: e2fsck not found (e2fsprogs)"; exit 1; }
if ! out=$(e2fsck -fn "$img" 2>&1); then
    echo "powercut-check: e2fsck -fn $img found problems:"
    echo "$out" | sed 's/^/    /'
    exit 1
fi
echo "powercut-check: e2fsck -fn: $(echo "$out" | tail -1)"
