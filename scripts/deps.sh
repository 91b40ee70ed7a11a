#!/usr/bin/env bash
# Installs the Debian 12 packages facebox builds and tests with (compilers included), as root
# or through sudo. Does nothing (and needs no network) when they are all there already.
# Usage: scripts/deps.sh            build + run packages
#        scripts/deps.sh --test     also what the test suite needs
#        scripts/deps.sh [--test] --list   only print the package names, one a line
# Every tool or module a test uses is listed in tests/requirements.txt, and the ctest
# `test_requirements` fails when one of them comes from a package that is not named here.
set -euo pipefail
test_deps='' list=''
for a in "$@"; do
  case $a in
    --test) test_deps=1 ;;
    --list) list=1 ;;
    -h|--help) sed -n '2,9p' "$0"; exit 0 ;;
    *) echo "deps.sh: unknown argument $a" >&2; exit 2 ;;
  esac
done

packages=(
  build-essential cmake ninja-build pkg-config git ccache
  libeigen3-dev
  libopencv-core-dev libopencv-imgproc-dev libopencv-imgcodecs-dev libopencv-videoio-dev
  libopencv-calib3d-dev
  libtomlplusplus-dev nlohmann-json3-dev libspdlog-dev libcli11-dev
  libturbojpeg0-dev
  libgpiod-dev libcamera-dev
  libsystemd-dev
  libusb-1.0-0-dev
  liblo-dev
  libboost-dev
  libltc-dev libasound2-dev
  libavformat-dev libavcodec-dev libavutil-dev
  libavahi-client-dev
  libgtest-dev libgmock-dev libbenchmark-dev
)
if [[ -n "$test_deps" ]]; then
  # scripts/cross-aarch64.sh: the pipeline tests cross-built for aarch64, run under qemu-user
  packages+=(crossbuild-essential-arm64 qemu-user googletest)
  # tests/fuzz/run.sh: the libFuzzer targets, built with Debian's clang (14) and its runtime
  # libraries (libFuzzer, ASan, UBSan)
  packages+=(clang libclang-rt-14-dev)
  # tests/systemd/check_unit.sh: systemd-analyze, systemd-sysusers, cpack's dpkg-shlibdeps
  packages+=(systemd dpkg-dev)
  # tests/web/run.sh: the status page in Chromium through playwright-core 1.61 (from npm;
  # it needs node >= 18, which Debian 12's nodejs 18 is). A NodeSource nodejs bundles npm
  # and conflicts with Debian's npm package, so npm only when there is none.
  packages+=(chromium nodejs)
  # (Once installed, Debian's npm stays on the list, so --list names what the tests use.)
  if ! command -v npm >/dev/null ||
     dpkg-query -W -f='${Status}' npm 2>/dev/null | grep -q "install ok installed"; then
    packages+=(npm)
  fi
  # tests/e2e/test_oscdump.cpp, tests/net: liblo's oscdump, a real OSC receiver
  packages+=(liblo-tools)
  # tests/net/test_network.py and tests/vm/host/compare.py: Debian's python3, its websockets
  packages+=(python3 python3-websockets)
  # the stage tests (issue 14): ffprobe reads the reference video; a private avahi-daemon
  # (with its own D-Bus system bus) that the box advertises to and `facebox discover` browses;
  # liblo's oscsend is in liblo-tools; avahi-utils: avahi-browse and avahi-publish, the
  # third-party browser and a plain web server in tests/net/test_discovery.py
  packages+=(ffmpeg avahi-daemon dbus avahi-utils)
  # tests/vm/: qemu under TCG; cpio, kmod (depmod), e2fsprogs (mke2fs -d) build the VM. The
  # guest's files all come from .debs it downloads (tests/vm/build.sh), none from the host.
  packages+=(qemu-system-x86 cpio kmod e2fsprogs xz-utils)
fi

if [[ -n "$list" ]]; then printf '%s\n' "${packages[@]}"; exit 0; fi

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
