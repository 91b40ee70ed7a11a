# tests/vm/lib.sh: helpers for the VM scenarios (guest side, busybox sh). A scenario starts
# with `. /lib.sh`, fails with `fail "why"` (exit 1) and passes by reaching its end (exit 0).
# The daemon is reached only over its HTTP API, as a user would: wget on 127.0.0.1:8080.
# busybox 1.35's wget crashes (SIGSEGV) with -T: time limits come from `timeout` instead.

FACEBOX_PORT=8080
FACEBOX_URL=http://127.0.0.1:$FACEBOX_PORT
FACEBOX_LOG=/tmp/facebox.log
FACEBOX_PID=
STATUS=/tmp/status.json

# Seconds since boot with two decimals, for log lines.
uptime_s() { cut -d' ' -f1 /proc/uptime; }
# Milliseconds since boot (10 ms resolution), for measuring deadlines.
now_ms() { awk '{printf "%d\n", $1 * 1000}' /proc/uptime; }
log() { echo "[$(uptime_s)] $*"; }
ok() { echo "[$(uptime_s)] ok: $*"; }

# fail MESSAGE: says why with the daemon's last words and state, then exits 1.
fail() {
    echo "[$(uptime_s)] FAIL: $*"
    if [ -n "$FACEBOX_PID" ]; then
        echo "--- facebox log (tail) ---"
        tail -n 25 "$FACEBOX_LOG" 2>/dev/null
        echo "--- /api/status ---"
        timeout 10 wget -qO- "$FACEBOX_URL/api/status" 2>/dev/null | cut -c1-1500
        echo
    fi
    exit 1
}

# Saves the daemon's log into the results folder whatever happens, and stops it.
_lib_exit() {
    [ -n "$FACEBOX_PID" ] && stop_facebox
    [ -f "$FACEBOX_LOG" ] && [ -d /results ] && cp "$FACEBOX_LOG" /results/ 2>/dev/null
    true
}
trap _lib_exit EXIT

# wait_for SECONDS COMMAND...: runs COMMAND every 0.1 s until it succeeds (0) or time is up (1).
wait_for() {
    _limit=$(( $(now_ms) + $1 * 1000 ))
    shift
    while :; do
        "$@" && return 0
        [ "$(now_ms)" -ge "$_limit" ] && return 1
        usleep 100000
    done
}

# video_node PATTERN: /dev/videoN of the first V4L2 node whose sysfs name matches the shell
# PATTERN (numbers depend on load order; names do not).
video_node() {
    for _d in /sys/class/video4linux/video*; do
        [ -e "$_d/name" ] || continue
        # shellcheck disable=SC2254  # $1 is a pattern on purpose
        case "$(cat "$_d/name")" in $1) echo "/dev/${_d##*/}"; return 0 ;; esac
    done
    return 1
}

# json_get PATH [FILE]: the scalar at PATH (dot-separated keys, array indices from 0, e.g.
# camera.state or markers.0.name) in one JSON document, strings unquoted; exit 1 if absent.
json_get() {
    awk -v want="$1" '
    function path(   p, k) { p = key[1]; for (k = 2; k <= depth; k++) p = p "." key[k]; return p }
    function value(v) { if (path() == want) { print v; found = 1; exit 0 } }
    BEGIN { RS = "\001" }
    { s = s $0 }
    END {
        n = length(s); depth = 0; i = 1; want_key = 0
        while (i <= n) {
            c = substr(s, i, 1)
            if (c == "{") { depth++; type[depth] = "o"; key[depth] = ""; want_key = 1; i++ }
            else if (c == "[") { depth++; type[depth] = "a"; key[depth] = 0; i++ }
            else if (c == "}" || c == "]") { depth--; i++ }
            else if (c == ",") { if (type[depth] == "a") key[depth]++; else want_key = 1; i++ }
            else if (c == ":" || c == " " || c == "\t" || c == "\n" || c == "\r") i++
            else if (c == "\"") {
                v = ""; j = i + 1
                while (j <= n) {
                    d = substr(s, j, 1)
                    if (d == "\\") {
                        e = substr(s, j + 1, 1)
                        if (e == "n") v = v "\n"; else if (e == "t") v = v "\t"
                        else if (e == "u") { v = v "?"; j += 4 } else v = v e
                        j += 2; continue
                    }
                    if (d == "\"") break
                    v = v d; j++
                }
                i = j + 1
                if (type[depth] == "o" && want_key) { key[depth] = v; want_key = 0 } else value(v)
            } else {
                j = i; while (j <= n && index(",}] \t\n\r", substr(s, j, 1)) == 0) j++
                value(substr(s, i, j - i)); i = j
            }
        }
        exit found ? 0 : 1
    }' ${2:+"$2"}
}

# status: fetches /api/status into $STATUS; 1 when the daemon does not answer.
status() { timeout 10 wget -qO "$STATUS.tmp" "$FACEBOX_URL/api/status" 2>/dev/null && mv "$STATUS.tmp" "$STATUS"; }
# field PATH: PATH in the last status fetched (see json_get).
field() { json_get "$1" "$STATUS"; }
# is FIELD VALUE: a fresh status has FIELD equal to VALUE (for wait_for).
is() { status && [ "$(field "$1")" = "$2" ]; }
# post PATH [BODY]: POST to the API, the answer on stdout.
post() { timeout 10 wget -qO- --post-data="${2:-}" "$FACEBOX_URL$1"; }

# facebox_config SOURCE WIDTH HEIGHT FPS FORMAT: a minimal config on stdout (one marker, no
# GPIO, state in /tmp, the API on 127.0.0.1:8080). Append tables such as [camera.controls].
facebox_config() {
    cat <<EOF
[camera]
source = "$1"
width = $2
height = $3
fps = $4
pixel_format = "$5"

[calibration]
profile_dir = "/tmp/facebox/profiles"

[http]
listen = "127.0.0.1:$FACEBOX_PORT"

[recording]
dir = "/tmp/facebox/takes"

[[marker]]
name = "dot"
color = "blue"
at = [$(($2 / 2)).0, $(($3 / 2)).0]
region = "face"
EOF
}

# start_facebox CONFIG [ARGS...]: `facebox run` in the background, returns once the API answers.
start_facebox() {
    _cfg=$1; shift
    mkdir -p /tmp/facebox
    log "facebox run --config $_cfg $*"
    facebox run --config "$_cfg" --quiet "$@" >>"$FACEBOX_LOG" 2>&1 &
    FACEBOX_PID=$!
    _t0=$(now_ms)
    # (a daemon that exits, a bad config say, fails at once rather than after the 60 s)
    wait_for 60 eval 'status || ! facebox_alive' || fail "facebox did not answer on $FACEBOX_URL within 60 s"
    facebox_alive || { _p=$FACEBOX_PID; FACEBOX_PID=; wait $_p; fail "facebox exited (status $?): $(tail -n 3 "$FACEBOX_LOG")"; }
    log "facebox up (pid $FACEBOX_PID) after $(( $(now_ms) - _t0 )) ms"
}

facebox_alive() { [ -n "$FACEBOX_PID" ] && kill -0 "$FACEBOX_PID" 2>/dev/null; }

# stop_facebox: SIGTERM, then SIGKILL after 10 s.
stop_facebox() {
    [ -n "$FACEBOX_PID" ] || return 0
    kill -TERM "$FACEBOX_PID" 2>/dev/null
    _i=0
    while kill -0 "$FACEBOX_PID" 2>/dev/null && [ $_i -lt 100 ]; do usleep 100000; _i=$((_i + 1)); done
    kill -KILL "$FACEBOX_PID" 2>/dev/null
    wait "$FACEBOX_PID" 2>/dev/null
    FACEBOX_PID=
}
