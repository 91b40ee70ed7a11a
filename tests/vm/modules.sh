#!/bin/bash
# tests/vm/modules.sh CACHE_DIR [DEBIAN_VERSION]
#
# Builds the kernel test drivers that Debian's kernel does not ship, as out-of-tree modules for
# the kernel that `linux-image-amd64` points to (or DEBIAN_VERSION, e.g. 6.1.194-1):
#   vimc.ko          drivers/media/test-drivers/vimc from linux-source-6.1, unchanged
#   gpio-sim.ko      drivers/gpio/gpio-sim.c + kernel/irq/irq_sim.c in one module, with
#                    handle_simple_irq(irq_to_desc(n)) -> generic_handle_irq(n) (irq_to_desc is
#                    not exported); needs configfs.ko loaded first
#   v4l2loopback.ko  the v4l2loopback-dkms source, plain kbuild
# and, beside them, `feeder` (tests/vm/feeder.c, gcc -static): the v4l2loopback frame feeder.
#
# The .debs (linux-headers-<abi>-amd64, -common, linux-kbuild-6.1, linux-source-6.1,
# v4l2loopback-dkms) are taken from CACHE_DIR/debs, and fetched there with `apt-get download`
# when absent (apt's own file names, so tests/vm/build.sh finds the same files). Nothing is
# installed. Cached: a module directory that has all three .ko files is not rebuilt (feeder is
# rebuilt when feeder.c changed). Progress goes to stderr; the LAST stdout line is the
# directory holding the .ko files: CACHE_DIR/modules/<debian version>.
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
[ $# -ge 1 ] || { echo "usage: $0 CACHE_DIR [DEBIAN_VERSION]" >&2; exit 2; }
mkdir -p "$1"
cache=$(cd "$1" && pwd)
debs=$cache/debs
mkdir -p "$debs"
log() { echo "modules.sh: $*" >&2; }
# Host tools: the kernel was built with gcc-12 (Debian 12's gcc), kbuild needs make, the
# source tarball xz; modinfo (kmod) checks the result; libc6-dev's libc.a links the feeder.
for t in apt-get apt-cache dpkg dpkg-deb tar xz make gcc gcc-12 strip cmp; do
    command -v $t >/dev/null || { log "$t not found (scripts/deps.sh --test installs it)"; exit 1; }
done

# --- which kernel ------------------------------------------------------------------------
ver=${2:-}
abi=
if [ -z "$ver" ]; then
    if ! apt-cache show linux-image-amd64 >/dev/null 2>&1; then
        log "apt lists missing: apt-get update"
        apt-get update -qq >&2 || true
    fi
    ver=$(apt-cache show --no-all-versions linux-image-amd64 2>/dev/null |
          awk '/^Version:/{print $2; exit}') || true
    img=$(apt-cache show --no-all-versions linux-image-amd64 2>/dev/null |
          sed -n 's/^Depends:.*\(linux-image-[0-9][^ ,]*-amd64\).*/\1/p' | head -1) || true
    if [ -n "$img" ]; then abi=${img#linux-image-}; abi=${abi%-amd64}; fi
fi
if [ -z "$ver" ]; then
    # Offline: the newest headers .deb already in the cache.
    f=$(ls "$debs"/linux-headers-*-amd64_*_amd64.deb 2>/dev/null | sort -V | tail -1) || true
    [ -n "$f" ] || { log "cannot tell the kernel version (no apt lists, no cached .debs)"; exit 1; }
    b=$(basename "$f"); ver=${b#*_}; ver=${ver%_amd64.deb}
fi
if [ -z "$abi" ]; then
    f=$(ls "$debs"/linux-headers-*-amd64_"$ver"_amd64.deb 2>/dev/null | head -1) || true
    if [ -n "$f" ]; then
        b=$(basename "$f"); abi=${b#linux-headers-}; abi=${abi%%-amd64_*}
    else
        img=$(apt-cache show "linux-image-amd64=$ver" 2>/dev/null |
              sed -n 's/^Depends:.*\(linux-image-[0-9][^ ,]*-amd64\).*/\1/p' | head -1) || true
        [ -n "$img" ] || { log "no linux-image-amd64 $ver known to apt"; exit 1; }
        abi=${img#linux-image-}; abi=${abi%-amd64}
    fi
fi
krel=$abi-amd64
out=$cache/modules/$ver
log "kernel $krel (Debian $ver) -> $out"

build_feeder() {
    local src=$here/feeder.c
    [ -f "$src" ] || return 0
    # Rebuilt when the source differs from the one it was built from (.feeder.c).
    if [ ! -x "$out/feeder" ] || ! cmp -s "$src" "$out/.feeder.c"; then
        log "building feeder (gcc -static)"
        gcc -static -s -O2 -Wall -Wextra -o "$out/feeder.tmp" "$src" >&2
        mv "$out/feeder.tmp" "$out/feeder"
        cp "$src" "$out/.feeder.c"
    fi
}

if [ -f "$out/vimc.ko" ] && [ -f "$out/gpio-sim.ko" ] && [ -f "$out/v4l2loopback.ko" ]; then
    mkdir -p "$out"
    build_feeder
    log "cached"
    echo "$out"
    exit 0
fi

# --- the .debs -----------------------------------------------------------------------------
fetch() {  # fetch PKG VERSION -> prints the .deb path
    local pkg=$1 v=$2 f
    f=$(ls "$debs/${pkg}_${v//:/%3a}"_*.deb 2>/dev/null | head -1) || true
    if [ -z "$f" ]; then
        log "apt-get download $pkg=$v"
        (cd "$debs" && apt-get download -q "$pkg=$v") >&2
        f=$(ls "$debs/${pkg}_${v//:/%3a}"_*.deb 2>/dev/null | head -1)
    fi
    [ -n "$f" ] || { log "no .deb for $pkg $v"; exit 1; }
    echo "$f"
}
loop_ver=$(ls "$debs"/v4l2loopback-dkms_*_all.deb 2>/dev/null | sort -V | tail -1) || true
if [ -n "$loop_ver" ]; then
    loop_ver=$(basename "$loop_ver"); loop_ver=${loop_ver#v4l2loopback-dkms_}; loop_ver=${loop_ver%_all.deb}
else
    loop_ver=$(apt-cache show --no-all-versions v4l2loopback-dkms | awk '/^Version:/{print $2; exit}')
fi
deb_hdr=$(fetch "linux-headers-$krel" "$ver")
deb_common=$(fetch "linux-headers-$abi-common" "$ver")
deb_kbuild=$(fetch linux-kbuild-6.1 "$ver")
deb_src=$(fetch linux-source-6.1 "$ver")
deb_loop=$(fetch v4l2loopback-dkms "$loop_ver")

# --- unpack ----------------------------------------------------------------------------------
work=$cache/modbuild/$ver
rm -rf "$work"
mkdir -p "$work/root" "$work/src"
t0=$SECONDS
for d in "$deb_hdr" "$deb_common" "$deb_kbuild" "$deb_loop"; do dpkg -x "$d" "$work/root"; done
hdr=$work/root/usr/src/linux-headers-$krel
[ -f "$hdr/Makefile" ] || { log "no headers Makefile in $deb_hdr"; exit 1; }
# The headers' Makefile includes the -common one by its absolute /usr/src path.
sed -i "s|/usr/src/|$work/root/usr/src/|g" "$hdr/Makefile"
log "extracting the driver sources from linux-source-6.1 $ver"
dpkg-deb --fsys-tarfile "$deb_src" |
    tar -xO ./usr/src/linux-source-6.1.tar.xz |
    tar -xJ -C "$work/src" --strip-components=1 --wildcards \
        'linux-source-6.1/drivers/media/test-drivers/vimc/*' \
        'linux-source-6.1/drivers/gpio/gpio-sim.c' \
        'linux-source-6.1/drivers/gpio/gpiolib.h' \
        'linux-source-6.1/kernel/irq/irq_sim.c'

# --- gpio-sim + irq_sim in one module -----------------------------------------------------------
gs=$work/gpio-sim
mkdir -p "$gs"
cp "$work/src/drivers/gpio/gpio-sim.c" "$work/src/drivers/gpio/gpiolib.h" "$gs/"
sed 's/handle_simple_irq(irq_to_desc(irqnum))/generic_handle_irq(irqnum)/' \
    "$work/src/kernel/irq/irq_sim.c" > "$gs/irq_sim.c"
grep -q 'generic_handle_irq(irqnum)' "$gs/irq_sim.c" ||
    { log "irq_sim.c: the irq_to_desc line to replace was not found"; exit 1; }
cat > "$gs/Makefile" <<'EOF'
obj-m := gpio-sim.o
gpio-sim-y := gpio-sim-core.o irq_sim.o
EOF
mv "$gs/gpio-sim.c" "$gs/gpio-sim-core.c"

vm=$work/vimc
cp -r "$work/src/drivers/media/test-drivers/vimc" "$vm"
lp=$(ls -d "$work"/root/usr/src/v4l2loopback-* | head -1)

kmake() {  # kmake DIR [VAR=VAL...]
    local dir=$1; shift
    log "kbuild $(basename "$dir")"
    make -s -C "$hdr" M="$dir" -j"$(nproc)" "$@" modules >&2
}
kmake "$gs"
kmake "$vm" CONFIG_VIDEO_VIMC=m
kmake "$lp"

mkdir -p "$out"
cp "$gs/gpio-sim.ko" "$vm/vimc.ko" "$lp/v4l2loopback.ko" "$out/"
strip --strip-debug "$out"/*.ko
for k in "$out"/*.ko; do
    vm_magic=$(modinfo -F vermagic "$k" 2>/dev/null || grep -a -o -m1 'vermagic=[^[:cntrl:]]*' "$k")
    case $vm_magic in *"$krel"*) ;; *) log "$k: vermagic '$vm_magic' is not $krel"; exit 1 ;; esac
done
rm -rf "$work"
build_feeder
log "built in $((SECONDS - t0)) s"
echo "$out"
