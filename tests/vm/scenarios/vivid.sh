# vivid: the V4L2 backend against the kernel's virtual video driver as a webcam.
#   - format negotiation: YUYV at 1280x720 and a rate vivid's webcam input offers
#   - [camera.controls] applied (read back with v4l2-ctl while the daemon streams)
#   - kernel timestamps: a take's time_s column increases strictly, one frame interval apart
#     on average (and camera.timestamps says "monotonic")
#   - MJPG requested from a device without it: a clear "bad format" error, daemon still up
. /lib.sh

modprobe vivid n_devs=1 node_types=0x1 input_types=0x0 num_inputs=1 || fail "modprobe vivid"
dev=$(video_node 'vivid-*-vid-cap') || fail "no vivid capture node in /sys/class/video4linux"
log "vivid capture node: $dev"

v4l2-ctl -d "$dev" --list-formats | grep -q "'YUYV'" || fail "$dev offers no YUYV"
# The fastest discrete rate of the webcam input at 1280x720 (12.5 fps on 6.1).
fps=$(v4l2-ctl -d "$dev" --list-frameintervals width=1280,height=720,pixelformat=YUYV |
      sed -n 's/.*(\([0-9.]*\) fps).*/\1/p' | sort -n | tail -1)
[ -n "$fps" ] || fail "vivid lists no frame interval for YUYV 1280x720"
log "vivid's fastest rate at 1280x720: $fps fps"

# Controls: values away from vivid's defaults (128) so that reading them back proves the
# daemon set them.
brightness=200 contrast=60 saturation=90
for c in brightness contrast saturation; do
    v4l2-ctl -d "$dev" -C $c | grep -q ": 128$" || fail "$c is not at vivid's default 128 before the test"
done
cfg=/tmp/vivid.toml
{
    facebox_config "v4l2:$dev" 1280 720 "$fps" YUYV
    printf '\n[camera.controls]\nbrightness = %s\ncontrast = %s\nsaturation = %s\n' \
        $brightness $contrast $saturation
} > $cfg

start_facebox $cfg --record vivid
wait_for 30 is camera.state streaming || fail "camera not streaming within 30 s"
ok "streaming"

status
[ "$(field camera.backend)" = v4l2 ] || fail "backend $(field camera.backend), expected v4l2"
[ "$(field camera.device)" = "$dev" ] || fail "device $(field camera.device), expected $dev"
[ "$(field camera.width)x$(field camera.height)" = 1280x720 ] ||
    fail "negotiated $(field camera.width)x$(field camera.height), expected 1280x720"
[ "$(field camera.pixel_format)" = YUYV ] || fail "pixel format $(field camera.pixel_format)"
got=$(field camera.fps)
awk -v a="$got" -v b="$fps" 'BEGIN { exit !(a > b * 0.99 && a < b * 1.01) }' ||
    fail "negotiated $got fps, asked for $fps"
ok "negotiated YUYV 1280x720 at $got fps"

for c in "brightness $brightness" "contrast $contrast" "saturation $saturation"; do
    set -- $c
    v=$(v4l2-ctl -d "$dev" -C "$1" | sed -n "s/^$1: //p")
    [ "$v" = "$2" ] || fail "control $1 reads back $v, config says $2"
done
ok "controls brightness=$brightness contrast=$contrast saturation=$saturation read back"

# Frames flow, and the measured rate matches the device's.
f1=$(field camera.frames)
sleep 3
status
f2=$(field camera.frames)
[ "$f2" -gt "$f1" ] || fail "camera.frames stuck at $f1"
live=$(field fps)
awk -v a="$live" -v b="$fps" 'BEGIN { exit !(a > b * 0.5 && a < b * 1.5) }' ||
    fail "measured $live fps, device paces $fps"
ok "frames $f1 -> $f2 in 3 s, $live fps"

# The daemon's own account of its clock. KNOWN BUG (reported): the camera manager publishes the
# V4L2 info when streaming starts, before the first frame sets it, so it reads "" here; the
# take's time_s below is the real check. "dequeue" (not the kernel's clock) is a failure.
ts=$(field camera.timestamps)
case $ts in
    monotonic) ok "camera.timestamps: monotonic" ;;
    "") log "warn: camera.timestamps is empty while streaming (known bug, see the comment)" ;;
    *) fail "camera.timestamps is '$ts', expected monotonic (the kernel's buffer timestamps)" ;;
esac
[ "$(field take.recording)" = true ] || fail "the --record take is not recording"
take=$(field take.id)
post /api/takes/stop >/dev/null || fail "POST /api/takes/stop"
wget -qO /tmp/markers.csv "$FACEBOX_URL/api/takes/$take/markers.csv" || fail "no markers.csv for take $take"
cp /tmp/markers.csv /results/ 2>/dev/null
# time_s comes from the buffers' kernel timestamps: strictly increasing, and on average one
# frame interval apart (up to 3: the pipeline may skip frames it could not keep up with).
# Single steps are not checked: under TCG vivid's thread runs late and then fills several
# buffers back to back, so the kernel's stamps come in bursts.
check=$(awk -F, -v fps="$fps" '
    NR == 1 { if ($2 != "time_s") { print "column 2 is " $2; exit 1 } next }
    NR > 2 && $2 <= t { print "time_s " $2 " after " t " (line " NR ")"; exit 1 }
    NR == 2 { t0 = $2 }
    { t = $2; rows++ }
    END {
        if (rows < 10) { print "only " rows " rows"; exit 1 }
        mean = (t - t0) / (rows - 1)
        if (mean < 0.5 / fps || mean > 3 / fps) { print "mean step " mean " s at " fps " fps"; exit 1 }
        printf "%d rows over %.2f s, mean step %.3f s\n", rows, t - t0, mean
    }' /tmp/markers.csv) ||
    fail "take timestamps: $check"
ok "take timestamps increase: $check"

stop_facebox
facebox_alive && fail "facebox did not stop"

# MJPG: vivid has none. The daemon must say so plainly and keep serving.
sed -i 's/^pixel_format = .*/pixel_format = "MJPG"/' $cfg
start_facebox $cfg
wait_for 20 eval 'status && [ -n "$(field camera.error)" ]' || fail "no camera.error with MJPG requested"
err=$(field camera.error)
log "camera.error: $(echo "$err" | cut -c1-100)..."
case $err in "bad format"*MJPG*) ;; *) fail "camera.error '$err' is not a bad-format error naming MJPG" ;; esac
[ "$(field camera.streaming)" = false ] || fail "streaming although MJPG is impossible"
[ "$(field state)" = "no camera" ] || fail "state '$(field state)' with MJPG impossible, expected 'no camera'"
sleep 2
facebox_alive || fail "facebox exited after the MJPG error"
status || fail "facebox stopped answering after the MJPG error"
ok "MJPG requested: a bad-format error naming MJPG, daemon still up"
