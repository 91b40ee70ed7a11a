# loopback: the V4L2 backend on a real /dev/videoN carrying chosen frames, end to end.
#   - v4l2loopback (exclusive_caps=1) fed by `feeder` (tests/vm/feeder.c): the performance part
#     of a `facebox synth` session (1280x720 YUYV, shipped 40-dot layout) looping at 30 fps,
#     rendered and calibrated offline ON THE HOST by tests/vm/host/loopback-prepare.sh and
#     shared as /results/host (loop.yuyv, facebox.toml, profile.json, truth.csv)
#   - the daemon on v4l2:/dev/videoN with --profile and --record for ~15 s: streaming over
#     the V4L2 backend, tracking, weights recorded
#   - the take goes to /results/take; tests/vm/host/loopback-check.sh then compares its
#     weights with the synth truth on the host (frame = camera sequence, aligned modulo the
#     loop length; weight RMSE < 0.05)
. /lib.sh

t_start=$(now_ms)
h=/results/host
for f in loop.yuyv facebox.toml profile.json; do
    [ -f $h/$f ] || fail "no $h/$f: run.sh must run tests/vm/host/loopback-prepare.sh first"
done
modprobe v4l2loopback exclusive_caps=1 card_label=facebox-loop || fail "modprobe v4l2loopback"
cam=$(video_node 'facebox-loop*') || fail "no v4l2loopback node in /sys/class/video4linux"
log "v4l2loopback node: $cam"

# The feeder loads its frames (several seconds over 9p) while the daemon starts: the daemon
# finds no capture device at first (exclusive_caps: only once a producer streams) and its
# camera manager retries every second, as it would for a camera plugged in late.
feeder "$cam" $h/loop.yuyv 1280 720 30 > /tmp/feeder.log 2>&1 &
feeder_pid=$!

cfg=/tmp/loopback.toml
# `source =` in [camera] only ([timecode] has one too), `listen =` in [http] only ([remote] has
# one too): section ranges, which the guest's sed (busybox) knows.
sed -e "/^\[camera\]/,/^\[/s|^source = .*|source = \"v4l2:$cam\"|" \
    -e 's|^profile_dir = .*|profile_dir = "/tmp/facebox/profiles"|' \
    -e 's|^dir = .*|dir = "/tmp/facebox/takes"|' \
    -e "/^\[http\]/,/^\[/s|^listen = .*|listen = \"127.0.0.1:$FACEBOX_PORT\"|" $h/facebox.toml > $cfg
start_facebox $cfg --profile $h/profile.json --record loopback

wait_for 60 grep -q streaming /tmp/feeder.log || { cat /tmp/feeder.log; fail "the feeder did not start"; }
log "$(grep loaded /tmp/feeder.log)"
loop=$(sed -n 's/.*loaded \([0-9]*\) frames.*/\1/p' /tmp/feeder.log)
v4l2-ctl -d "$cam" --get-fmt-video | grep -q "Width/Height *: *1280/720" ||
    fail "$cam: $(v4l2-ctl -d "$cam" --get-fmt-video)"
wait_for 30 is camera.state streaming || fail "camera not streaming within 30 s"
[ "$(field camera.backend)" = v4l2 ] || fail "backend $(field camera.backend), expected v4l2"
[ "$(field camera.width)x$(field camera.height) $(field camera.pixel_format)" = "1280x720 YUYV" ] ||
    fail "negotiated $(field camera.width)x$(field camera.height) $(field camera.pixel_format)"
ok "streaming $(field camera.device) 1280x720 YUYV over V4L2"
wait_for 30 is state tracking || fail "not tracking within 30 s (state $(field state))"
ok "tracking"
wait_for 10 is take.recording true || fail "--record did not start a take"
id=$(field take.id)
t_rec=$(now_ms)

f1=$(field frames)
sleep 5
status
f2=$(field frames)
[ "$f2" -gt "$f1" ] || fail "frames stuck at $f1"
log "pipeline: $(( (f2 - f1) / 5 )) fps over 5 s, fps $(field fps), camera dropped $(field camera.dropped), lost $(field lost)"
[ "$(field state)" = tracking ] || fail "state $(field state) while the loop plays"
# ~15 s of recording in all.
while [ $(( $(now_ms) - t_rec )) -lt 15000 ]; do usleep 200000; done
status
log "take $id: $(field take.frames) frames, $(field take.duration_s) s; camera frames $(field camera.frames), dropped $(field camera.dropped)"
facebox_alive || fail "facebox died"
stop_facebox
kill $feeder_pid 2>/dev/null
wait $feeder_pid 2>/dev/null
tail -1 /tmp/feeder.log

takedir=/tmp/facebox/takes/$id
[ -s $takedir/weights.csv ] || fail "no $takedir/weights.csv"
rows=$(($(wc -l < $takedir/weights.csv) - 1))
[ "$rows" -ge 150 ] || fail "take has only $rows weight rows in ~15 s"
grep -q '"state": *"complete"' $takedir/take.json || fail "take not complete: $(cat $takedir/take.json)"
mkdir -p /results/take
cp $takedir/* /results/take/ || fail "copying the take to /results/take"
echo "$loop" > /results/take/loop_frames
ok "take $id: $rows rows copied to /results/take for the host's comparison with the truth"
log "loopback scenario took $(( ($(now_ms) - t_start) / 1000 )) s"
