# libcamera: the libcamera backend against the kernel's vimc driver.
# vm: udev  (libcamera finds no camera unless systemd-udevd runs: /init starts it for this line)
#   - vimc loaded, its sensors' formats set with media-ctl (6.1: STREAMON fails with EPIPE
#     otherwise), `cam -l` lists the camera
#   - the daemon on libcamera:0 at a size libcamera's vimc handler takes as it is (multiples of
#     6: 636x480): streaming, frames increasing, backend libcamera
#   - state "searching": vimc's test pattern has no markers
. /lib.sh

t_start=$(now_ms)
modprobe vimc || fail "modprobe vimc (built by tests/vm/modules.sh)"
udevadm settle --timeout=10
media=
for m in /dev/media*; do
    [ -e "$m" ] || continue
    media-ctl -d "$m" -p 2>/dev/null | grep -q "driver *vimc" && { media=$m; break; }
done
[ -n "$media" ] || fail "no vimc media device (/dev/media*: $(ls /dev/media* 2>/dev/null))"
log "vimc media device $media"
# 636x480 out of the scaler's x3 = 212x160 from the sensors.
for s in "Sensor A" "Sensor B"; do
    media-ctl -d "$media" -V "\"$s\":0[fmt:SRGGB8_1X8/212x160]" || fail "media-ctl: format of $s"
done
media-ctl -d "$media" -p | grep -A3 "entity.*Sensor" | grep "fmt:" | sed 's/^/    /'

cam -l > /tmp/cam.txt 2>&1
sed 's/^/    /' /tmp/cam.txt
grep -q "^1: " /tmp/cam.txt || fail "cam -l lists no camera (udevd running? IPA found?)"
ok "libcamera sees: $(sed -n 's/^1: //p' /tmp/cam.txt)"

# One small blue dot on the white bar at the left of vimc's colour bars (white, yellow, cyan,
# green, magenta, red, blue, black; 79.5 px each at 636): its search window, 3x its size when
# lost, stays inside that bar, below the sensor's text overlay (top left, down to y ~240).
# Cyan, magenta and blue all count as blue paint, and the bars' edges and the text have colour
# fringes after debayering, so elsewhere the "dot" could be found.
cfg=/tmp/libcamera.toml
facebox_config "libcamera:0" 636 480 30 YUYV | sed 's/^at = .*/at = [36.0, 400.0]\nwindow = [16, 16]/' > $cfg
start_facebox $cfg
wait_for 40 is camera.state streaming || fail "camera not streaming within 40 s (state $(field camera.state): $(field camera.error))"
[ "$(field camera.backend)" = libcamera ] || fail "backend $(field camera.backend), expected libcamera"
[ "$(field camera.width)x$(field camera.height)" = 636x480 ] ||
    fail "negotiated $(field camera.width)x$(field camera.height), expected 636x480"
ok "streaming: $(field camera.description), $(field camera.width)x$(field camera.height) $(field camera.pixel_format)"

f1=$(field camera.frames)
sleep 3
status
f2=$(field camera.frames)
[ "$f2" -gt "$f1" ] || fail "camera.frames stuck at $f1"
log "camera frames $f1 -> $f2 in 3 s, fps $(field fps), bad $(field camera.bad_frames), dropped $(field camera.dropped)"
timeout 10 wget -qO /results/snapshot.jpg "$FACEBOX_URL/snapshot.jpg" 2>/dev/null  # for a person to look at
wait_for 10 is state searching || fail "state $(field state), expected searching (no markers in vimc's pattern)"
[ "$(field markers.0.lost)" = true ] || fail "marker not lost on a pattern without markers"
ok "frames flowing, state searching, the dot lost"
[ "$(field camera.bad_frames)" = 0 ] || log "note: $(field camera.bad_frames) bad frames"
facebox_alive || fail "facebox died"
t0=$(now_ms)
stop_facebox
log "facebox stopped in $(( $(now_ms) - t0 )) ms"
# stop_facebox sends SIGKILL after 10 s: say so when the daemon did not finish by itself.
grep -q "stopped after" "$FACEBOX_LOG" ||
    log "WARNING: facebox did not finish stopping within 10 s of SIGTERM on libcamera (killed)"
log "libcamera scenario took $(( ($(now_ms) - t_start) / 1000 )) s"
