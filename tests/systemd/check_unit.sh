#!/usr/bin/env bash
# The generated unit, installed into a scratch root exactly as `cmake --install` lays it out,
# must pass `systemd-analyze verify` and score an exposure of at most 2.5 in
# `systemd-analyze security --offline=yes`.
# Usage: check_unit.sh BUILD_DIR
set -euo pipefail
build=$1
command -v systemd-analyze >/dev/null || { echo "systemd-analyze missing"; exit 77; }
root=$(mktemp -d)
trap 'rm -rf "$root"' EXIT
# The box layout: the presets configure the prefix /usr (unit, sysconfdir /etc).
DESTDIR="$root" cmake --install "$build" >/dev/null
unit="$root/usr/lib/systemd/system/facebox.service"
test -f "$unit"
test -x "$root/usr/bin/facebox"
test -f "$root/etc/facebox/facebox.toml"
test -f "$root/usr/lib/sysusers.d/facebox.conf"
test -f "$root/usr/lib/udev/rules.d/60-facebox.rules"
"$root/usr/bin/facebox" check-config "$root/etc/facebox/facebox.toml" >/dev/null

# verify against this machine's systemd (its standard targets), with ExecStart= pointing at
# the binary in the scratch root (verify checks the executable exists).
mkdir -p "$root/check"
sed "s|^ExecStart=/usr/bin/facebox|ExecStart=$root/usr/bin/facebox|" "$unit" >"$root/check/facebox.service"
SYSTEMD_LOG_LEVEL=notice systemd-analyze verify "$root/check/facebox.service"
out=$(systemd-analyze security --offline=yes --root="$root" "$unit" 2>&1)
level=$(sed -n 's/.*Overall exposure level for facebox.service: \([0-9.]*\).*/\1/p' <<<"$out")
echo "exposure: $level"
[[ -n "$level" ]] || { echo "$out"; exit 1; }
awk -v l="$level" 'BEGIN { exit !(l <= 2.5) }' || { echo "$out" | grep -E '✗' ; echo "exposure $level > 2.5"; exit 1; }

# sysusers.d creates the user and its device groups (in the scratch root).
mkdir -p "$root/etc"
touch "$root/etc/passwd" "$root/etc/group" "$root/etc/shadow" "$root/etc/gshadow"
systemd-sysusers --root="$root" "$root/usr/lib/sysusers.d/facebox.conf"
grep -q '^facebox:' "$root/etc/passwd"
for g in video plugdev gpio; do grep -q "^$g:.*facebox" "$root/etc/group" || { echo "facebox not in $g"; exit 1; }; done

# The .deb: maintainer scripts, the config as a conffile, the unit.
pkgdir="$root/pkg"
(cd "$build" && cpack -G DEB -B "$pkgdir" >/dev/null)
deb=$(ls "$pkgdir"/facebox_*.deb)
mkdir -p "$root/control"
dpkg-deb -e "$deb" "$root/control"
test -x "$root/control/postinst"
test -x "$root/control/prerm"
grep -qx /etc/facebox/facebox.toml "$root/control/conffiles"
grep -q 'systemctl enable facebox.service' "$root/control/postinst"
grep -q 'systemd-sysusers facebox.conf' "$root/control/postinst"
dpkg-deb -c "$deb" >"$root/contents"
grep -q './usr/lib/systemd/system/facebox.service' "$root/contents"
echo "unit ok: verify clean, exposure $level; sysusers ok; $(basename "$deb") ok"
