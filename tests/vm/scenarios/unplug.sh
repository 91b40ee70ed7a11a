# unplug: vivid's platform device unbound mid-stream and bound again, 5 times. The daemon must
# stay up, say "no camera" within 3 s of each unbind and stream again within 2 s of each bind.
. /lib.sh

cycles=5
modprobe vivid n_devs=1 node_types=0x1 input_types=0x0 num_inputs=1 || fail "modprobe vivid"
dev=$(video_node 'vivid-*-vid-cap') || fail "no vivid capture node"
drv=/sys/bus/platform/drivers/vivid
[ -e $drv/vivid.0 ] || fail "vivid.0 is not bound to $drv"
fps=$(v4l2-ctl -d "$dev" --list-frameintervals width=1280,height=720,pixelformat=YUYV |
      sed -n 's/.*(\([0-9.]*\) fps).*/\1/p' | sort -n | tail -1)
[ -n "$fps" ] || fail "vivid lists no frame interval for YUYV 1280x720"

facebox_config "v4l2:$dev" 1280 720 "$fps" YUYV > /tmp/unplug.toml
start_facebox /tmp/unplug.toml
wait_for 30 is camera.state streaming || fail "camera not streaming within 30 s"
ok "streaming from $dev at $fps fps"

# streaming_again FRAMES: the camera streams and the pipeline got frames past the count FRAMES.
streaming_again() { is camera.state streaming && [ "$(field frames)" -gt "$1" ]; }

worst=0
i=1
while [ $i -le $cycles ]; do
    sleep 1
    echo vivid.0 > $drv/unbind || fail "cycle $i: unbind failed"
    t0=$(now_ms)
    wait_for 3 is state "no camera" || fail "cycle $i: state '$(field state)' 3 s after unbind, expected 'no camera'"
    t1=$(now_ms)
    facebox_alive || fail "cycle $i: facebox died on unbind"
    log "cycle $i: unbound, 'no camera' after $((t1 - t0)) ms ($(field camera.error))"
    sleep 1
    facebox_alive || fail "cycle $i: facebox died while unbound"
    status; f0=$(field frames)
    echo vivid.0 > $drv/bind || fail "cycle $i: bind failed"
    t0=$(now_ms)
    [ -e "$dev" ] || wait_for 2 test -e "$dev" || fail "cycle $i: $dev did not come back"
    wait_for 2 streaming_again "$f0" || fail "cycle $i: not streaming 2 s after bind (camera.state '$(field camera.state)')"
    t1=$(now_ms)
    dt=$((t1 - t0))
    [ $dt -gt $worst ] && worst=$dt
    ok "cycle $i: bound, streaming again after $dt ms"
    i=$((i + 1))
done

sleep 2
status || fail "facebox stopped answering"
facebox_alive || fail "facebox died"
[ "$(field camera.state)" = streaming ] || fail "not streaming at the end"
losses=$(field camera.losses)
[ "$losses" -ge $cycles ] 2>/dev/null || fail "camera.losses is $losses after $cycles unplugs"
ok "$cycles unplug cycles: daemon up, worst replug $worst ms, $losses losses counted"
