#!/bin/bash
# tests/vm/build.sh [--cache DIR] [--facebox PATH]
#
# Builds what tests/vm/run.sh boots: Debian's own kernel, an initramfs (busybox, the kernel
# modules, the facebox binary under test, tests/vm/init as /init, tests/vm/lib.sh, the
# scenarios) and usr.img, a read-only ext4 image mounted on /usr holding the shared libraries of
# facebox and of the tools: v4l2-ctl, media-ctl, the gpiod tools, systemd-udevd + udevadm with
# their rules, libcamera's `cam` and vimc IPA. Modules: vivid, configfs, virtio, ext4 and 9p
# from Debian's kernel; vimc, gpio-sim, v4l2loopback (and the feeder) from tests/vm/modules.sh.
#
# Everything comes from .debs fetched with `apt-get download` into CACHE/debs and unpacked with
# `dpkg -x` into CACHE/root: nothing is installed on the host, and nothing of the host goes
# into the guest: the packages are the tools' and those owning facebox's libraries (named by
# the host's dpkg database), with their whole run-time dependency closure; a library that
# resolves only on the host stops the build. The kernel is whatever linux-image-amd64 points to.
#
# Cache (default $XDG_CACHE_HOME/facebox-vm, else ~/.cache/facebox-vm):
#   debs/ root/      the .debs (apt's file names, shared with modules.sh), all unpacked in one tree
#   modules/         modules.sh's builds
#   vmlinux          the kernel, uncompressed for qemu's PVH boot
#   usr.img base.cpio top.cpio initramfs.cpio   see "What boots" below; each rebuilt only when
#                    a hash of its inputs changes (base.hash, initramfs.hash)
# The last stdout line is "KERNEL INITRD USR_IMAGE"; progress goes to stderr.
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
cache=${XDG_CACHE_HOME:-$HOME/.cache}/facebox-vm
facebox=${FACEBOX:-}
while [ $# -gt 0 ]; do
    case $1 in
        --cache) cache=$2; shift 2 ;;
        --facebox) facebox=$2; shift 2 ;;
        -h|--help) sed -n '2,/^set /{/^set /d;p}' "$0"; exit 0 ;;
        *) echo "build.sh: unknown argument $1" >&2; exit 2 ;;
    esac
done
log() { echo "build.sh: $*" >&2; }
die() { echo "build.sh: $*" >&2; exit 1; }
[ -n "$facebox" ] || die "no facebox binary: pass --facebox PATH (or FACEBOX=PATH)"
[ -x "$facebox" ] || die "$facebox: not an executable"
facebox=$(readlink -f "$facebox")
for t in apt-get apt-cache dpkg dpkg-deb cpio depmod ldd sha256sum flock mke2fs xz; do
    command -v $t >/dev/null || die "$t not found (scripts/deps.sh --test installs it)"
done
mkdir -p "$cache/debs" "$cache/root"
cache=$(cd "$cache" && pwd)
debs=$cache/debs root=$cache/root
# One build at a time per cache (ctest -j, or two run.sh by hand).
exec 9>"$cache/.lock"
flock 9
t_start=$SECONDS

# --- which kernel and packages ----------------------------------------------------------
# Every file of the guest comes from a package downloaded here, never from the host: the tools'
# packages and the packages that own facebox's libraries (named by the host's dpkg database:
# the binary was linked there), each with its whole run-time dependency closure. The library
# closure below then refuses any library that resolves outside the unpacked packages.
tools=(busybox-static udev v4l-utils gpiod libcamera-ipa libcamera-tools alsa-utils)
# The owners are looked up once per binary (dpkg -S is slow): kept in CACHE/owners.
owners_key=$( { sha256sum "$facebox"; stat -c %Y /var/lib/dpkg/status; } | sha256sum | cut -c1-16)
if [ "$(head -1 "$cache/owners" 2>/dev/null)" = "$owners_key" ]; then
    mapfile -t owners < <(tail -n +2 "$cache/owners")
else
    host_libs=$( { ldd "$facebox" 2>/dev/null || true; } | awk '$2 == "=>" && $3 ~ /^\// {print $3}' | sort -u)
    [ -n "$host_libs" ] || die "ldd $facebox printed no libraries"
    # Debian 12 merged /usr: dpkg knows a library by the path its package ships (with or
    # without /usr), an alternatives symlink (libblas.so.3) by the file it points to. One
    # dpkg -S for every candidate path of every library.
    declare -A candidates=()
    while read -r l; do
        r=$(readlink -f "$l")
        for c in "$l" "${l#/usr}" "/usr$l" "$r" "${r#/usr}" "/usr$r"; do candidates[$c]=$l; done
    done <<<"$host_libs"
    declare -A owner_of=()
    while IFS= read -r line; do
        pkg=${line%%: *} path=${line#*: }
        pkg=${pkg%%,*}
        [ -n "${candidates[$path]:-}" ] && owner_of[${candidates[$path]}]=${pkg%%:*}
    done < <(dpkg -S "${!candidates[@]}" 2>/dev/null | grep -v '^diversion')
    owners=()
    while read -r l; do
        [ -n "${owner_of[$l]:-}" ] ||
            die "$l (a library of facebox) belongs to no Debian package: cannot take it from a download"
        owners+=("${owner_of[$l]}")
    done <<<"$host_libs"
    mapfile -t owners < <(printf '%s\n' "${owners[@]}" | sort -u)
    printf '%s\n' "$owners_key" "${owners[@]}" > "$cache/owners"
fi
# deps_closure PACKAGE...: the packages PACKAGE... need to run (Depends and Pre-Depends,
# recursively), one name per line. Of alternatives the first is taken, of a virtual package the
# first package that provides it: what apt chooses for an install on a bare system.
deps_closure() {
    local -A have=()
    local todo=("$@") next p
    while [ ${#todo[@]} -gt 0 ]; do
        for p in "${todo[@]}"; do have[$p]=1; done
        mapfile -t next < <(apt-cache depends --no-recommends --no-suggests --no-conflicts \
                                --no-breaks --no-replaces --no-enhances "${todo[@]}" 2>/dev/null | awk '
            /^[^ ]/ { in_group = 0; virt = 0; next }
            /^    / { if (virt) { print $1; virt = 0; chosen = 1 } next }
            /^ [ |](Pre)?Depends: / {
                if (!in_group) chosen = 0
                virt = 0
                if (!chosen) { if ($2 ~ /^</) virt = 1; else { print $2; chosen = 1 } }
                in_group = substr($0, 2, 1) == "|"
            }')
        todo=()
        for p in "${next[@]}"; do [ -n "${have[$p]:-}" ] || { have[$p]=1; todo+=("$p"); }; done
    done
    printf '%s\n' "${!have[@]}" | sort
}
# The kernel is the one linux-image-amd64 depends on (same Debian version as the metapackage).
# Resolving costs seconds (apt-cache per dependency level): the answer is kept in
# CACHE/resolved until apt's lists change (apt-get update) or the starting packages do.
resolved=$cache/resolved
sig="# v2 ${tools[*]} ${owners[*]}"
if [ -f "$resolved" ] && [ "$(head -1 "$resolved")" = "$sig" ] &&
   [ -z "$(find /var/lib/apt/lists -maxdepth 1 -newer "$resolved" -name '*Packages*' 2>/dev/null | head -1)" ]; then
    :
else
    if ! apt-cache show linux-image-amd64 >/dev/null 2>&1; then
        log "apt lists missing: apt-get update"
        apt-get update -qq >&2 || true
    fi
    apt-cache show linux-image-amd64 >/dev/null 2>&1 ||
        die "apt knows no linux-image-amd64 (no package lists, and apt-get update failed)"
    log "resolving the guest's packages (${#tools[@]} tools, ${#owners[@]} packages of facebox's libraries)"
    mapfile -t userland < <(deps_closure "${tools[@]}" "${owners[@]}")
    answer=$(apt-cache show --no-all-versions linux-image-amd64 "${userland[@]}" 2>/dev/null) ||
        die "apt-cache show failed for the guest's packages"
    { echo "$sig"
      awk '/^Package:/{p = $2} /^Version:/{print p, $2}
           p == "linux-image-amd64" && /^Depends:/ {
               if (match($0, /linux-image-[0-9][^ ,]*-amd64/)) print "kernel", substr($0, RSTART, RLENGTH)}' <<<"$answer"
    } > "$resolved.tmp"
    mv "$resolved.tmp" "$resolved"
fi
declare -A want=()
while read -r p v; do
    case $p in "#"*) ;; kernel) img=$v ;; linux-image-amd64) kver=${v//%3a/:} ;; *) want[$p]=${v//%3a/:} ;; esac
done < "$resolved"
[ -n "${img:-}" ] && [ -n "${kver:-}" ] || { rm -f "$resolved"; die "linux-image-amd64 points to no kernel"; }
krel=${img#linux-image-}
want[$img]=$kver
log "kernel $krel (Debian $kver)"

fetch=()
for p in "${!want[@]}"; do
    v=${want[$p]//:/%3a}
    ls "$debs/${p}_${v}"_*.deb >/dev/null 2>&1 && continue
    # The same file apt-get install left in apt's own cache is as good as a download.
    f=$(ls /var/cache/apt/archives/"${p}_${v}"_*.deb 2>/dev/null | head -1) || true
    if [ -n "$f" ] && cp "$f" "$debs/" 2>/dev/null; then continue; fi
    fetch+=("$p=${want[$p]}")
done
if [ ${#fetch[@]} -gt 0 ]; then
    log "apt-get download ${fetch[*]}"
    (cd "$debs" && apt-get download -q -o APT::Sandbox::User=root "${fetch[@]}") >&2 || die "apt-get download failed"
fi
mkdir -p "$root/.unpacked"
for p in "${!want[@]}"; do
    v=${want[$p]//:/%3a}
    f=$(ls "$debs/${p}_${v}"_*.deb | head -1)
    b=$(basename "$f")
    [ -e "$root/.unpacked/$b" ] && continue
    log "dpkg -x $b"
    dpkg -x "$f" "$root"
    touch "$root/.unpacked/$b"
done
kmods=$root/lib/modules/$krel
[ -f "$root/boot/vmlinuz-$krel" ] || die "no vmlinuz-$krel in the unpacked kernel"
[ -f "$kmods/modules.dep" ] || depmod -b "$root" "$krel"

# --- out-of-tree modules (tests/vm/modules.sh, the other half of the harness) -----------------
extra=
if [ -f "$here/modules.sh" ]; then
    extra=$(bash "$here/modules.sh" "$cache" "$kver" | tail -1) ||
        die "tests/vm/modules.sh failed: vimc, gpio-sim and v4l2loopback cannot be built"
    [ -d "$extra" ] || die "tests/vm/modules.sh printed '$extra', not a directory"
else
    log "no tests/vm/modules.sh: vimc, gpio-sim and v4l2loopback left out"
fi

# --- what goes in ------------------------------------------------------------------------------
# Modules from Debian's kernel (their dependencies are added from modules.dep). 6.1 has
# virtio-pci, virtio-blk and ext4 as modules: /init loads them to mount usr.img (ext4 wants
# crc32c even without metadata checksums), and 9p's share needs virtio-pci too; netfs and
# fscache come with 9p's modules.dep. snd-aloop (ALSA's loopback sound card) carries LTC into
# the daemon's ALSA capture (the ltc scenario); snd, snd-pcm, snd-timer come with it.
kernel_modules=(vivid configfs virtio_pci virtio_blk crc32c_generic ext4 9p 9pnet_virtio snd_aloop)
bins=(/usr/bin/v4l2-ctl /usr/bin/media-ctl /usr/bin/gpiodetect /usr/bin/gpioinfo /usr/bin/gpioget
      /usr/bin/gpioset /usr/bin/gpiomon /usr/bin/gpiofind /bin/udevadm /lib/systemd/systemd-udevd
      /usr/bin/cam /usr/lib/x86_64-linux-gnu/libcamera/vimc_ipa_proxy /usr/bin/aplay)
# Library folders of the unpacked packages: the standard ones, then subfolders that hold
# libraries (alternatives such as blas/ and lapack/, whose symlinks update-alternatives would
# make at install time, pulseaudio/...). In the guest every library lands in the standard
# folder under the name it was asked for, so the guest's loader finds it without a cache.
libpath=$root/usr/lib/x86_64-linux-gnu:$root/lib/x86_64-linux-gnu:$root/usr/lib:$root/lib:$root/usr/lib/x86_64-linux-gnu/systemd:$root/lib/systemd
libpath+=$(find "$root/usr/lib/x86_64-linux-gnu" "$root/lib/x86_64-linux-gnu" -mindepth 2 -maxdepth 3 \
               -name 'lib*.so*' -printf ':%h' 2>/dev/null | tr ':' '\n' | sort -u | grep -v '^$' |
           grep -v '/libcamera$\|/gdcm\|/gstreamer' | tr '\n' ':' | sed 's/^/:/; s/:$//') || true
# closure FILE...: "GUEST_PATH SOURCE" for every shared library they need, SOURCE in $root. A
# library found outside $root came from the host (no downloaded package had it): "HOST path";
# one not found at all: "MISSING name". The dynamic loader is libc6's, at its ABI path.
closure() {
    local f
    for f in "$@"; do [ -f "$f" ] || die "$f: not in the unpacked packages"; done
    { LD_LIBRARY_PATH=$libpath ldd "$@" 2>/dev/null || true; } | awk -v root="$root/" '
        /not found/ {print "MISSING " $1; next}
        /:$/ {next}
        $2 == "=>" && $3 ~ /^\// {
            if (index($3, root) != 1) { print "HOST " $3; next }
            n = split($1, a, "/"); print "/usr/lib/x86_64-linux-gnu/" a[n], $3; next }
        $1 ~ /^\// { n = split($1, a, "/"); print $1, root "lib/x86_64-linux-gnu/" a[n] }' | sort -u
}
# in_root PATH: the file PATH of the unpacked packages, every symlink followed inside $root (an
# absolute target is $root + target, as the guest will see it), never out onto the host: udev's
# /lib/systemd/systemd-udevd is a link to /bin/udevadm, which a plain test or cp -L would take
# from the host, and a fresh machine has no udev (found by ../shared/tools/fresh-machine.sh).
in_root() {
    local p=$1 n=0 t
    while [ -L "$root$p" ]; do
        t=$(readlink "$root$p")
        case $t in /*) p=$t ;; *) p=$(dirname "$p")/$t ;; esac
        n=$((n + 1))
        [ $n -lt 40 ] || die "$1: a symlink loop in the unpacked packages"
    done
    printf '%s\n' "$root$p"
}
guest_bins=()
for b in "${bins[@]}"; do guest_bins+=("$(in_root "$b")"); done
ipa=$root/usr/lib/x86_64-linux-gnu/libcamera/ipa_vimc.so
# ldd over 250 libraries takes seconds: the answer is kept while the binary, the unpacked
# packages and the host's installed packages (dpkg's status file) stay the same.
closure_key=$( { sha256sum "$facebox"; ls "$root/.unpacked"; stat -c %Y /var/lib/dpkg/status; echo "${bins[*]}"; } |
              sha256sum | cut -c1-16)
if [ "$(head -1 "$cache/closure" 2>/dev/null)" = "$closure_key" ]; then
    lib_list=$(tail -n +2 "$cache/closure")
else
    lib_list=$(closure "$facebox" "${guest_bins[@]}" "$ipa")
    grep -q '^MISSING\|^HOST' <<<"$lib_list" || printf '%s\n%s\n' "$closure_key" "$lib_list" > "$cache/closure"
fi
if grep -q '^MISSING' <<<"$lib_list"; then
    die "libraries not found for the initramfs: $(grep '^MISSING' <<<"$lib_list" | cut -d' ' -f2 | tr '\n' ' ')"
fi
if grep -q '^HOST' <<<"$lib_list"; then
    die "libraries only the host has, in no downloaded package: $(grep '^HOST' <<<"$lib_list" | cut -d' ' -f2 | tr '\n' ' ')"
fi

# What boots, in three parts (measured on this 2-core class under load: qemu moves an initrd
# into the guest at ~30 MiB/s under TCG, so 300 MiB of libraries in the initramfs cost ~13 s
# per boot; on a disk the guest reads only the pages it touches):
#   usr.img     ext4, read-only, mounted on /usr: the libraries, tools, udev, libcamera's IPA.
#               Rebuilt only when those change.
#   base.cpio   busybox (in /bin, /sbin), the kernel modules, /etc: ~10 MiB, rebuilt with usr.img
#   top.cpio    the facebox binary, /init, lib.sh, the scenarios: rebuilt when one changes.
#   initramfs.cpio = base.cpio + top.cpio (the kernel unpacks concatenated archives in turn)
# and vmlinux, the kernel uncompressed from Debian's vmlinuz: qemu boots its ELF PVH entry
# directly, which saves the ~5 s the xz decompressor takes under TCG.
base_hash=$( {
    echo "$krel $kver ${kernel_modules[*]} ${bins[*]}"
    sha256sum "$0"
    [ -n "$extra" ] && (cd "$extra" && sha256sum ./*)
    echo "$lib_list"
    ls "$root/.unpacked"
} | sha256sum | cut -c1-16)
top_hash=$( (cd "$here" && sha256sum "$facebox" init lib.sh scenarios/*.sh) | sha256sum | cut -c1-16)
out=$cache/initramfs.cpio
if [ ! -f "$cache/vmlinux" ] || [ "$root/boot/vmlinuz-$krel" -nt "$cache/vmlinux" ]; then
    # As the kernel's scripts/extract-vmlinux: the payload after the first xz magic.
    off=$(LC_ALL=C grep -obUa $'\xfd''7zXZ' "$root/boot/vmlinuz-$krel" | head -1 | cut -d: -f1)
    [ -n "$off" ] || die "vmlinuz-$krel: no xz payload"
    tail -c +$((off + 1)) "$root/boot/vmlinuz-$krel" | xz -dc > "$cache/vmlinux.tmp" 2>/dev/null || true
    [ "$(head -c 4 "$cache/vmlinux.tmp" | od -An -c | tr -d ' ')" = "177ELF" ] || die "vmlinuz-$krel: no ELF inside"
    mv "$cache/vmlinux.tmp" "$cache/vmlinux"
fi
print_result() { echo "$cache/vmlinux $out $cache/usr.img"; }
if [ -f "$out" ] && [ -f "$cache/usr.img" ] &&
   [ "$(cat "$cache/initramfs.hash" 2>/dev/null)" = "$base_hash $top_hash" ]; then
    log "initramfs and usr.img up to date"
    print_result
    exit 0
fi
# Staged in RAM when there is a tmpfs: writing 300 MiB twice to a busy disk costs seconds.
tmp_root=$cache
[ -d /dev/shm ] && [ -w /dev/shm ] && tmp_root=/dev/shm
st=$(mktemp -d "$tmp_root/facebox-vm-stage.XXXXXX")
trap 'rm -rf "$st"' EXIT
ir=$st/initramfs us=$st/usr
mkdir -p "$ir" "$us"
# put SRC DEST: a file (links followed) to DEST of the guest, which lives on usr.img: /bin,
# /lib... are taken as /usr/bin, /usr/lib... (Debian 12's merged /usr).
put() {
    local dest=$2
    case $dest in /usr/*) ;; *) dest=/usr$dest ;; esac
    dest=$us${dest#/usr}
    mkdir -p "$(dirname "$dest")"
    cp -L "$1" "$dest"
}
archive() {  # archive DIR OUT: DIR as an uncompressed newc cpio, owned by root
    (cd "$1" && find . -mindepth 1 | LC_ALL=C sort | cpio -o -H newc --quiet -R 0:0) > "$2.tmp"
    mv "$2.tmp" "$2"
}

if [ ! -f "$cache/base.cpio" ] || [ ! -f "$cache/usr.img" ] ||
   [ "$(cat "$cache/base.hash" 2>/dev/null)" != "$base_hash" ]; then
    t_base=$SECONDS
    # --- usr.img ----------------------------------------------------------------------------
    for b in "${bins[@]}"; do put "$(in_root "$b")" "$b"; done
    while read -r dest src; do put "$src" "$dest"; done <<<"$lib_list"
    # libcamera: the vimc IPA (its .sign lets it run in-process), its proxy (above) and config.
    cp "$ipa" "$ipa.sign" "$us/lib/x86_64-linux-gnu/libcamera/"
    mkdir -p "$us/share/libcamera"
    cp -r "$root/usr/share/libcamera/ipa" "$us/share/libcamera/"
    # udev: its rules and helpers (v4l_id gives the /dev/v4l/by-* links).
    cp -r "$root/lib/udev" "$us/lib/"
    # ALSA's configuration (libasound2-data): libasound reads alsa.conf to open any device.
    cp -r "$root/usr/share/alsa" "$us/share/"
    size=$(( $(du -sm "$us" | cut -f1) * 115 / 100 + 16 ))
    # No journal, no metadata checksums (ext4 would need crc32c's module to mount it).
    mke2fs -q -F -t ext4 -O ^has_journal,^metadata_csum -E root_owner=0:0 -L usr -d "$us" \
        "$cache/usr.img.tmp" "${size}M" || die "mke2fs -d failed (e2fsprogs >= 1.43 needed)"
    mv "$cache/usr.img.tmp" "$cache/usr.img"

    # --- base.cpio ----------------------------------------------------------------------------
    mkdir -p "$ir"/{bin,sbin,lib,usr,dev,proc,sys,run,tmp,results,etc,root,scenarios}
    # The libraries' and tools' usual paths lead into /usr (the mounted image).
    for d in lib64 lib/x86_64-linux-gnu lib/udev lib/systemd; do ln -s /usr/$d "$ir/$d"; done
    cp "$root/bin/busybox" "$ir/bin/busybox"
    # Every applet in /bin or /sbin of the initramfs, not /usr (hidden once the image is mounted).
    for a in $("$root/bin/busybox" --list-full); do
        case $a in */*) ;; *) continue ;; esac
        d=${a%/*}; d=${d#usr/}
        [ -e "$ir/$d/${a##*/}" ] || ln -s /bin/busybox "$ir/$d/${a##*/}"
    done
    ln -sf /usr/bin/udevadm "$ir/bin/udevadm"
    mkdir -p "$ir/etc/udev"
    cp -r "$root/etc/udev/." "$ir/etc/udev/" 2>/dev/null || true
    # Accounts and groups the udev rules name (video, input, kvm...): the host's system ones.
    echo "root:x:0:0:root:/root:/bin/sh" > "$ir/etc/passwd"
    awk -F: '$3 < 1000 || $1 == "nogroup" {print $1 ":x:" $3 ":"}' /etc/group > "$ir/etc/group"
    echo "127.0.0.1 localhost" > "$ir/etc/hosts"

    # Kernel modules: kernel_modules and what modules.dep says they need, plus modules.sh's.
    mdest=$ir/lib/modules/$krel
    mkdir -p "$mdest"
    cp "$kmods"/modules.{order,builtin,builtin.modinfo} "$mdest/" 2>/dev/null || true
    declare -A seen=()
    add_module() {
        local name=${1//-/_} line path
        line=$(awk -v n="$name" -F: '{f = $1; sub(/.*\//, "", f); sub(/\.ko.*$/, "", f); gsub(/-/, "_", f)
                                      if (f == n) {print; exit}}' "$kmods/modules.dep")
        if [ -z "$line" ]; then
            grep -q "/${1}.ko" "$kmods/modules.builtin" 2>/dev/null && return 0
            die "module $1 is neither in modules.dep nor built in"
        fi
        for path in ${line/:/ }; do
            [ -n "${seen[$path]:-}" ] && continue
            seen[$path]=1
            mkdir -p "$mdest/$(dirname "$path")"
            cp "$kmods/$path" "$mdest/$path"
        done
    }
    for m in "${kernel_modules[@]}"; do add_module "$m"; done
    if [ -n "$extra" ]; then
        # vimc and v4l2loopback use the media core vivid brings (videodev, videobuf2, v4l2-tpg).
        mkdir -p "$mdest/extra"
        for f in "$extra"/*; do
            case $f in
                *.ko) cp "$f" "$mdest/extra/" ;;
                *) [ -f "$f" ] && [ -x "$f" ] && cp "$f" "$ir/bin/" ;;
            esac
        done
    fi
    depmod -b "$ir" "$krel"
    # /dev/console for the kernel's first open, before /init mounts devtmpfs (mknod needs root;
    # without the node /init reopens the console itself).
    mknod -m 600 "$ir/dev/console" c 5 1 2>/dev/null || true
    archive "$ir" "$cache/base.cpio"
    echo "$base_hash" > "$cache/base.hash"
    log "usr.img $(du -m --apparent-size "$cache/usr.img" | cut -f1) MiB, base.cpio $(( $(stat -c %s "$cache/base.cpio") / 1048576 )) MiB in $((SECONDS - t_base)) s"
    rm -rf "$ir" && mkdir -p "$ir"
fi

mkdir -p "$ir/bin" "$ir/scenarios"
cp "$facebox" "$ir/bin/facebox"
install -m 755 "$here/init" "$ir/init"
cp "$here/lib.sh" "$ir/lib.sh"
cp "$here"/scenarios/*.sh "$ir/scenarios/"
archive "$ir" "$cache/top.cpio"
cat "$cache/base.cpio" "$cache/top.cpio" > "$out.tmp"
mv "$out.tmp" "$out"
echo "$base_hash $top_hash" > "$cache/initramfs.hash"
log "initramfs $(( $(stat -c %s "$out") / 1048576 )) MiB ready in $((SECONDS - t_start)) s"
print_result
