#!/bin/bash
# tests/vm/run.sh SCENARIO [--facebox PATH] [--cache DIR] [--keep] [--timeout S] [--shell] [-v]
#
# Boots the test VM (tests/vm/build.sh, run first: it does nothing when up to date) under qemu's
# software emulation and runs tests/vm/scenarios/SCENARIO.sh in it.
#   --facebox PATH  the binary under test (default $FACEBOX, else build/release/firmware-app/facebox)
#   --cache DIR     downloads and builds (default $XDG_CACHE_HOME/facebox-vm or ~/.cache/facebox-vm)
#   --keep          results into a new timestamped folder instead of replacing the last one
#   --timeout S     the scenario's time limit inside the guest (default 240; per boot)
#   --shell         a shell on the console after the scenario (interactive use; last boot)
#   -v              show the whole guest console as it runs
# Results: CACHE/results/SCENARIO[-TIME]/ (shared with the guest over 9p as /results):
# console.log, verdict, dmesg.txt and whatever the scenario copies there. Optional host hooks:
# host/SCENARIO-prepare.sh (inputs into /results/host) and host/SCENARIO-check.sh (after).
# A scenario's header may ask for a writable data disk ("# vm: disk 256M") and for several
# boots on it ("# vm: boots 11"), every one but the last ended by a power cut; see below.
# Exit: 0 passed, 1 failed, 2 usage, 77 qemu cannot run here (the reason is printed).
set -uo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
repo=$(cd "$here/../.." && pwd)
scenario='' cache='' keep='' shell='' verbose='' timeout=240
facebox=${FACEBOX:-$repo/build/release/firmware-app/facebox}
usage() { sed -n '2,17p' "$0" >&2; exit 2; }
while [ $# -gt 0 ]; do
    case $1 in
        --facebox) facebox=$2; shift 2 ;;
        --cache) cache=$2; shift 2 ;;
        --keep) keep=1; shift ;;
        --timeout) timeout=$2; shift 2 ;;
        --shell) shell=1; shift ;;
        -v|--verbose) verbose=1; shift ;;
        -h|--help) usage ;;
        -*) echo "run.sh: unknown option $1" >&2; usage ;;
        *) [ -z "$scenario" ] || usage; scenario=$1; shift ;;
    esac
done
[ -n "$scenario" ] || usage
[ -f "$here/scenarios/$scenario.sh" ] ||
    { echo "run.sh: no scenario $scenario (have: $(cd "$here/scenarios" && ls *.sh | sed 's/\.sh$//' | tr '\n' ' '))" >&2; exit 2; }

# Skip (77) only when qemu itself cannot run; anything wrong on our side is a failure.
qemu=$(command -v qemu-system-x86_64) ||
    { echo "run.sh: SKIP: qemu-system-x86_64 not found (apt-get install qemu-system-x86, or scripts/deps.sh --test)"; exit 77; }

cache=${cache:-${XDG_CACHE_HOME:-$HOME/.cache}/facebox-vm}
t0=$SECONDS
files=$("$here/build.sh" --cache "$cache" --facebox "$facebox" | tail -1) ||
    { echo "run.sh: FAIL: tests/vm/build.sh failed"; exit 1; }
read -r kernel initrd usrimg <<<"$files"
t_build=$((SECONDS - t0))

cache=$(cd "$cache" && pwd)
results=$cache/results/$scenario
# Two runs of one scenario on one cache (ctest twice, or by hand) would share this folder, and
# the 9p share and the data disk with it: the second waits for the first.
mkdir -p "$cache/results"
exec 8>"$cache/results/.$scenario.lock"
flock 8
[ -n "$keep" ] && results=$results-$(date +%Y%m%d-%H%M%S)
rm -rf "$results"
mkdir -p "$results"
log=$results/console.log

# Host-side hooks of a scenario (optional): host/SCENARIO-prepare.sh HOSTDIR FACEBOX CACHE
# makes inputs the guest finds in /results/host (footage rendered on the host, say);
# host/SCENARIO-check.sh RESULTS judges what the guest left there, after a guest pass.
if [ -f "$here/host/$scenario-prepare.sh" ]; then
    bash "$here/host/$scenario-prepare.sh" "$results/host" "$(readlink -f "$facebox")" "$cache" ||
        { echo "run.sh: FAIL $scenario: tests/vm/host/$scenario-prepare.sh failed"; exit 1; }
fi

# Per-scenario VM options, from header lines of the script:
#   "# vm: disk SIZE"  a writable ext4 disk made for this run (RESULTS/disk.img; the files a
#                      host prepare hook put in RESULTS/host/disk go in as its first contents),
#                      the guest's /var/lib/facebox
#   "# vm: boots N"    N boots in a row on that disk; every boot but the last must end in a
#                      power cut (below)
script=$here/scenarios/$scenario.sh
disk_size=$(sed -n 's/^# vm: disk \([0-9][0-9]*[KMG]\)\b.*/\1/p' "$script" | head -1)
boots=$(sed -n 's/^# vm: boots \([0-9][0-9]*\)\b.*/\1/p' "$script" | head -1)
boots=${boots:-1}
disk_opt=()
if [ -n "$disk_size" ]; then
    command -v mke2fs >/dev/null || { echo "run.sh: FAIL $scenario: mke2fs not found (e2fsprogs)"; exit 1; }
    seed=()
    [ -d "$results/host/disk" ] && seed=(-d "$results/host/disk")
    # Made like the box's own: ext4 with its journal (the guest mounts it data=ordered), every
    # inode table written now so that no lazy init runs in the guest. Sparse: ~20 MB on the host.
    mke2fs -q -F -t ext4 -L facebox-data -m 0 -E lazy_itable_init=0,lazy_journal_init=0,root_owner=0:0 \
        "${seed[@]}" "$results/disk.img" "$disk_size" ||
        { echo "run.sh: FAIL $scenario: mke2fs of a $disk_size disk failed"; exit 1; }
    # cache=none (O_DIRECT, the host's page cache bypassed): the guest sees a disk with a
    # volatile write cache that it must flush, as the box's flash; a guest write goes to the
    # host file as it is issued and a guest flush is an fdatasync of that file. A power cut
    # (the guest's immediate reset, or qemu killed) then loses exactly what the guest kernel
    # still held: its page cache and its uncommitted journal. tests/vm/README.md has why not
    # the other modes.
    # shellcheck disable=SC2054
    disk_opt=(-drive "file=$results/disk.img,if=virtio,format=raw,cache=none")
fi

# run_boot N OUT: boots the VM once (boot N of $boots), its console into OUT; sets rc to
# qemu's exit status.
run_boot() {
    # no_timer_check: under TCG on a loaded host the kernel's IO-APIC timer check can miss
    # its ticks and panic at boot ("IO-APIC + timer doesn't work!"); the timer itself works.
    local append="console=ttyS0 rdinit=/init panic=-1 quiet loglevel=4 no_timer_check scenario=$scenario timeout=$timeout"
    [ "$boots" -gt 1 ] && append+=" boot=$1 boots=$boots"
    [ -n "$shell" ] && [ "$1" = "$boots" ] && append+=" shell=1"
    # As in shared/vm-notes.md: TCG (no KVM on these machines), q35, isa-debug-exit on 0xf4 for
    # the verdict, 9p for the results folder; plus usr.img as a read-only virtio disk (/usr),
    # and the scenario's writable disk if it asked for one.
    # shellcheck disable=SC2054  # commas inside qemu option values
    local cmd=("$qemu" -accel tcg -machine q35 -cpu max -smp 2 -m 1024 -nographic -no-reboot
         -kernel "$kernel" -initrd "$initrd" -append "$append" -nic none
         -drive "file=$usrimg,if=virtio,format=raw,readonly=on"
         "${disk_opt[@]}"
         -device isa-debug-exit,iobase=0xf4,iosize=0x04
         -virtfs "local,path=$results,mount_tag=host,security_model=none")
    if [ -n "$shell" ] && [ "$1" = "$boots" ]; then
        "${cmd[@]}" 2>>"$results/qemu.err" | tee "$2"
        rc=${PIPESTATUS[0]}
    elif [ -n "$verbose" ]; then
        timeout -k 5 $((timeout + 180)) "${cmd[@]}" </dev/null 2>>"$results/qemu.err" | tee "$2"
        rc=${PIPESTATUS[0]}
    else
        timeout -k 5 $((timeout + 180)) "${cmd[@]}" </dev/null >"$2" 2>>"$results/qemu.err"
        rc=$?
    fi
}

t1=$SECONDS
rc=0 cut_error=''
if [ "$boots" = 1 ]; then
    run_boot 1 "$log"
else
    # Multi-boot: boot after boot on the same disk. Every boot but the last ends in a power
    # cut the guest makes itself: it writes /results/cut.N (9p: in the host's file when write()
    # returns) and then `echo b > /proc/sysrq-trigger`, an immediate reset without any sync.
    # With -no-reboot a guest reset makes qemu exit with status 0, which a verdict never gives
    # (2v+1). A kernel panic also resets (panic=-1) and also exits 0: a cut boot is one that
    # exited 0 with the guest's cut.N and the kernel's "sysrq: Resetting" on the console, and
    # no panic. Anything else ends the run as a failure.
    : > "$log"
    for ((b = 1; b <= boots; b++)); do
        echo "=== run.sh: boot $b of $boots ===" >> "$log"
        run_boot $b "$results/console.boot.log"
        cat "$results/console.boot.log" >> "$log"
        [ $b = "$boots" ] && break
        if [ $rc = 0 ] && [ -f "$results/cut.$b" ] && grep -q "sysrq: Resetting" "$results/console.boot.log" &&
           ! grep -q "Kernel panic" "$results/console.boot.log"; then
            continue
        fi
        if [ $rc = 0 ]; then
            cut_error="boot $b of $boots reset without the guest's power cut (no cut.$b, no sysrq, or a panic)"
        elif [ $rc = 3 ]; then
            cut_error="boot $b of $boots failed (the guest's verdict; see its console)"
        elif [ $rc = 1 ]; then
            cut_error="boot $b of $boots ended with a verdict (qemu exit 1) instead of a power cut"
        elif [ $rc = 124 ] || [ $rc = 137 ]; then
            cut_error="boot $b of $boots: qemu killed after $((timeout + 180)) s"
        else
            cut_error="boot $b of $boots: qemu exited $rc"
        fi
        break
    done
    rm -f "$results/console.boot.log"
fi
t_vm=$((SECONDS - t1))
boot=$(sed -n 's/.*vm: booted in \([0-9.]*\) s.*/\1/p' "$log" | tr '\n' ' ' | sed 's/ $//; s/ /, /g')
timing="build/check ${t_build} s, qemu ${t_vm} s (guest boot ${boot:-?} s)"
[ "$boots" -gt 1 ] && timing="build/check ${t_build} s, qemu ${t_vm} s for $boots boots (guest boots ${boot:-?} s)"

# qemu's own status is 2v+1 for a write of v to port 0xf4 (1 passed, 3 failed), but qemu also
# exits 1 on its own errors: a pass needs the guest's word too.
if ! grep -q "SeaBIOS\|Linux version\|vm: " "$log" && [ -s "$results/qemu.err" ]; then
    echo "run.sh: SKIP: qemu could not start a VM here (exit $rc):"
    sed 's/^/    /' "$results/qemu.err" | head -20
    exit 77
fi
verdict=fail
if [ -n "$cut_error" ]; then echo "run.sh: $cut_error"
elif [ $rc = 1 ] && grep -q "^vm: PASS $scenario" "$log"; then verdict=pass
elif [ $rc = 3 ]; then :
elif [ $rc = 124 ] || [ $rc = 137 ]; then echo "run.sh: qemu killed after $((timeout + 180)) s"
elif [ "$(cat "$results/verdict" 2>/dev/null)" = 0 ] && grep -q "^vm: PASS $scenario" "$log"; then verdict=pass
else echo "run.sh: qemu exited $rc without a passing verdict from the guest"
fi

if [ $verdict = pass ] && [ -f "$here/host/$scenario-check.sh" ]; then
    bash "$here/host/$scenario-check.sh" "$results" || { verdict=fail; echo "run.sh: tests/vm/host/$scenario-check.sh failed"; }
fi
if [ $verdict = pass ]; then
    [ -n "$verbose$shell" ] || grep -E "^(\[[0-9.]+\] |vm: )" "$log" | grep -Ev "^\[ *[0-9]+\.[0-9]{6}\]" || true
    echo "run.sh: PASS $scenario: $timing; results in $results"
    exit 0
fi
[ -n "$verbose$shell" ] || { echo "--- guest console (last 80 lines of $log) ---"; tail -n 80 "$log"; }
[ -s "$results/qemu.err" ] && { echo "--- qemu stderr ---"; cat "$results/qemu.err"; }
echo "run.sh: FAIL $scenario: $timing; results in $results"
exit 1
