#!/usr/bin/env bash
# One command from a fresh Debian 12 machine to a running facebox on its built-in demo camera:
# installs what it needs, builds the release preset, runs `facebox run --demo`.
# Extra arguments go to `facebox run` (e.g. --every 30, --frames 300).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/deps.sh
cmake --preset release >/dev/null
cmake --build --preset release --target facebox
exec build/release/firmware-app/facebox run --demo "$@"
