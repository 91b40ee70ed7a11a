# Sourced by tests/vm/host/SCENARIO-prepare.sh HOSTDIR FACEBOX CACHE: makes (or reuses) a
# session in CACHE/sessions/NAME and links its files into HOSTDIR, which the guest sees as
# /results/host (run.sh shares CACHE/results/SCENARIO over 9p).
set -euo pipefail
[ $# = 3 ] || { echo "usage: $0 HOSTDIR FACEBOX CACHE" >&2; exit 2; }
hostdir=$1 facebox=$2 cache=$3
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
# share_session NAME CONFIG LOOP_FRAMES FILE...: FILEs of the session into HOSTDIR.
share_session() {
    local name=$1 config=$2 loop=$3 f
    shift 3
    "$here/make-session.sh" "$cache/sessions/$name" "$facebox" "$config" "$loop"
    mkdir -p "$hostdir"
    for f in "$@"; do
        ln -f "$cache/sessions/$name/$f" "$hostdir/$f" 2>/dev/null ||
            cp "$cache/sessions/$name/$f" "$hostdir/$f"
    done
}
