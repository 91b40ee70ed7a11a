#!/usr/bin/env bash
# Installs the Debian 12 packages facebox builds and tests with (compilers included), as root
# or through sudo. Does nothing (and needs no network) when they are all there already.
# Usage: scripts/deps.sh            build + run packages
#        scripts/deps.sh --test     also what the test suite needs
set -euo pipefail

packages=(
  build-essential cmake ninja-build pkg-config git
  libeigen3-dev
  libopencv-core-dev libopencv-imgproc-dev libopencv-imgcodecs-dev libopencv-videoio-dev
  libtomlplusplus-dev nlohmann-json3-dev libspdlog-dev libcli11-dev
  libturbojpeg0-dev
  libgpiod-dev libcamera-dev
  libsystemd-dev
  libusb-1.0-0-dev
  liblo-dev
  libboost-dev
  libgtest-dev libgmock-dev libbenchmark-dev
)
if [[ "${1:-}" == "--test" ]]; then
  # scripts/cross-aarch64.sh: the pipeline tests cross-built for aarch64, run under qemu-user
  packages+=(crossbuild-essential-arm64 qemu-user googletest)
  # tests/systemd/check_unit.sh: systemd-analyze, systemd-sysusers, cpack's dpkg-shlibdeps
  packages+=(systemd dpkg-dev)
  # tests/web/run.sh: the status page in Chromium through playwright-core 1.61 (from npm;
  # it needs node >= 18, which Debian 12's nodejs 18 is). A NodeSource nodejs bundles npm
  # and conflicts with Debian's npm package, so npm only when there is none.
  packages+=(chromium nodejs)
  command -v npm >/dev/null || packages+=(npm)
  # tests/e2e/test_oscdump.cpp: liblo's oscdump, a real OSC receiver
  packages+=(liblo-tools)
  # tests/vm/: qemu under TCG; cpio, kmod (depmod), e2fsprogs (mke2fs -d) build the VM. Its tools
  # come from .debs it downloads, part of their libraries from the host (v4l-utils, gpiod, udev)
  packages+=(qemu-system-x86 busybox-static v4l-utils gpiod udev cpio kmod e2fsprogs xz-utils)
fi

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
[[ ${#missing[@]} -eq 0 ]] && exit 0

echo "facebox: installing ${#missing[@]} Debian packages: ${missing[*]}" >&2
sudo=()
if [[ $(id -u) -ne 0 ]]; then
  command -v sudo >/dev/null || { echo "facebox: need root or sudo to install packages" >&2; exit 1; }
  sudo=(sudo)
fi
export DEBIAN_FRONTEND=noninteractive
"${sudo[@]}" apt-get update -qq
"${sudo[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
