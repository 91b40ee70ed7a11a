#!/usr/bin/env bash
# The status page in Chromium against the real daemon (ctest web_status_page):
#     tests/web/run.sh FACEBOX_BINARY ARTIFACT_DIR
# Starts `facebox run --demo` on a free loopback port with a temporary config, profile and
# take directories, then runs status_page.mjs (playwright-core, installed with `npm ci` on
# first use). Screenshots and the daemon's log end up in ARTIFACT_DIR. Exits 77 (skipped)
# only when node or chromium cannot run here at all; everything else is a pass or a failure.
set -euo pipefail

here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
[[ $# -eq 2 ]] || { echo "usage: $0 FACEBOX_BINARY ARTIFACT_DIR" >&2; exit 2; }
bin=$1
artifacts=$2
export CHROMIUM=${CHROMIUM:-/usr/bin/chromium}

skip() { echo "web_status_page: SKIP: $*" >&2; exit 77; }
fail() { echo "web_status_page: FAIL: $*" >&2; exit 1; }

command -v node >/dev/null || skip "node is not installed (scripts/deps.sh --test)"
node -e 'process.exit(Number(process.versions.node.split(".")[0]) >= 18 ? 0 : 1)' ||
  skip "node >= 18 is needed, this is $(node --version)"
[[ -x $CHROMIUM ]] || skip "$CHROMIUM is not installed (scripts/deps.sh --test)"
timeout 60 "$CHROMIUM" --headless --no-sandbox --disable-gpu --dump-dom about:blank >/dev/null 2>&1 ||
  skip "$CHROMIUM does not start headless"
[[ -x $bin ]] || fail "no facebox binary at $bin"

# playwright-core, pinned in package-lock.json. One npm at a time for parallel build trees.
if [[ ! -d $here/node_modules/playwright-core ]]; then
  command -v npm >/dev/null || fail "npm is not installed (scripts/deps.sh --test)"
  exec 9>"${TMPDIR:-/tmp}/facebox-web-npm.lock"
  flock 9
  if [[ ! -d $here/node_modules/playwright-core ]]; then
    (cd "$here" && npm ci --no-audit --no-fund --loglevel=error) || fail "npm ci in $here failed"
  fi
  exec 9>&-
fi

mkdir -p "$artifacts"
tmp=$(mktemp -d "${TMPDIR:-/tmp}/facebox-web.XXXXXX")
pid=
cleanup() {
  if [[ -n $pid ]] && kill -0 "$pid" 2>/dev/null; then
    kill -TERM "$pid" 2>/dev/null || true
    for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -KILL "$pid" 2>/dev/null || true
    wait "$pid" 2>/dev/null || true
  fi
  rm -rf "$tmp"
}
trap cleanup EXIT
trap 'exit 1' INT TERM

port=$(node -e 'const s = require("net").createServer().listen(0, "127.0.0.1", () => {
  console.log(s.address().port); s.close(); });')
config=$tmp/facebox.toml
sed -e "s|^listen = .*|listen = \"127.0.0.1:$port\"|" \
    -e "s|^profile_dir = .*|profile_dir = \"$tmp/profiles\"|" \
    -e "s|^dir = .*|dir = \"$tmp/takes\"|" \
    "$root/config/facebox.toml" >"$config"
for key in "listen = \"127.0.0.1:$port\"" "profile_dir = \"$tmp/profiles\"" "dir = \"$tmp/takes\""; do
  grep -qF "$key" "$config" || fail "could not set $key in a copy of config/facebox.toml"
done
mkdir -p "$tmp/profiles" "$tmp/takes"

log=$artifacts/facebox.log
"$bin" run --demo --config "$config" --quiet >"$log" 2>&1 &
pid=$!
base=http://127.0.0.1:$port
up=0
for _ in $(seq 120); do
  kill -0 "$pid" 2>/dev/null || { tail -n 20 "$log" >&2; fail "facebox exited before serving $base"; }
  if node -e 'fetch(process.argv[1]).then((r) => process.exit(r.ok ? 0 : 1), () => process.exit(1))' \
       "$base/api/status" 2>/dev/null; then
    up=1
    break
  fi
  sleep 0.25
done
[[ $up -eq 1 ]] || { tail -n 20 "$log" >&2; fail "no answer from $base/api/status within 30 s"; }

node "$here/status_page.mjs" "$base" "$artifacts"
