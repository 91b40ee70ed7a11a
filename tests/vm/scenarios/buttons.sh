# buttons: the libgpiod panel against the kernel's gpio-sim driver, driven like real buttons.
#   - a gpio-sim chip with lines REST, POSE, RECORD, LED (0..3); the daemon requests them as
#     consumer "facebox" (the chip named by its gpio-sim chip_name, active_low: facebox asks
#     for pull-ups, so a press is pull-down and a release pull-up on sim_gpioN/pull)
#   - every press bounces (five pull flips back to back, well inside debounce_ms)
#   - REST hold 3 s abandons a calibration
#   - REST, POSE, POSE hold 2 s (back one step), then POSE x N (N = the config's groups)
#     completes a calibration: a live-*.json profile in profile_dir, made active
#   - RECORD starts a take (a take directory with weights.csv) and stops it
#   - the LED: steady on while tracking, blinking while calibrating, on with dark blips while
#     recording (sampled from sim_gpio3/value)
# The camera is v4l2loopback playing a four-dot synthetic face at 640x360 (rendered on the
# host by tests/vm/host/buttons-prepare.sh, shared as /results/host).
. /lib.sh

t_start=$(now_ms)
modprobe gpio-sim || fail "modprobe gpio-sim (built by tests/vm/modules.sh)"
cfs=/sys/kernel/config/gpio-sim
[ -d $cfs ] || fail "no $cfs (configfs not mounted, or gpio-sim did not register)"
mkdir $cfs/box $cfs/box/bank0 || fail "mkdir in $cfs"
echo 4 > $cfs/box/bank0/num_lines
i=0
for n in REST POSE RECORD LED; do
    mkdir $cfs/box/bank0/line$i && echo $n > $cfs/box/bank0/line$i/name || fail "naming line $i"
    i=$((i + 1))
done
echo 1 > $cfs/box/live || fail "gpio-sim: live"
chip=$(cat $cfs/box/bank0/chip_name)
dev=$(cat $cfs/box/dev_name)
sim=/sys/devices/platform/$dev/$chip
[ -e "$sim/sim_gpio0/pull" ] || fail "no $sim/sim_gpio0/pull"
log "gpio-sim chip $chip ($sim)"
# Released buttons before the daemon starts: high (active low).
for l in 0 1 2; do echo pull-up > $sim/sim_gpio$l/pull; done

# The camera: v4l2loopback fed the four-dot footage rendered on the host
# (tests/vm/host/buttons-prepare.sh: /results/host/loop.yuyv, 640x360, looping at 30 fps).
# The demo camera would need no files, but it renders too slowly under emulation.
[ -f /results/host/loop.yuyv ] || fail "no /results/host/loop.yuyv: run.sh must run tests/vm/host/buttons-prepare.sh"
modprobe v4l2loopback exclusive_caps=1 card_label=facebox-loop || fail "modprobe v4l2loopback"
cam=$(video_node 'facebox-loop*') || fail "no v4l2loopback node"
feeder "$cam" /results/host/loop.yuyv 640 360 30 > /tmp/feeder.log 2>&1 &
feeder_pid=$!

cfg=/tmp/buttons.toml
cat > $cfg <<EOF
[camera]
source = "v4l2:$cam"
width = 640
height = 360
fps = 30

[calibration]
capture_frames = 10
profile_dir = "/tmp/facebox/profiles"

[http]
listen = "127.0.0.1:$FACEBOX_PORT"

[recording]
dir = "/tmp/facebox/takes"

[gpio]
chip = "$chip"
rest_line = 0
pose_line = 1
record_line = 2
led_line = 3
active_low = true
debounce_ms = 30

EOF
# (synth put its own source line into [camera], just above the layout: not ours)
sed -n '/^# --- layout/,$p' /results/host/facebox.toml | grep -v '^source = ' >> $cfg
groups=$(grep -c '^\[\[group\]\]' $cfg)

# --- helpers -------------------------------------------------------------------------------
# down LINE / up LINE: one bouncing contact: five flips back to back, ending on the new level.
down() {
    _p=$sim/sim_gpio$1/pull
    echo pull-down > $_p; echo pull-up > $_p; echo pull-down > $_p; echo pull-up > $_p
    echo pull-down > $_p
}
up() {
    _p=$sim/sim_gpio$1/pull
    echo pull-up > $_p; echo pull-down > $_p; echo pull-up > $_p; echo pull-down > $_p
    echo pull-up > $_p
}
press() { down $1; usleep 200000; up $1; }           # 0.2 s: a press, not a hold
hold() { down $1; usleep $(($2 * 1000)); up $1; }    # hold LINE MS
REST=0 POSE=1 RECORD=2
# calibrated STEP: the calibration is active at STEP and not capturing.
calibrated() { status && [ "$(field calibration.active)" = true ] &&
    [ "$(field calibration.capturing)" = false ] && [ "$(field calibration.step)" = "$1" ]; }
not_calibrating() { status && [ "$(field calibration.active)" = false ]; }
# led_pattern: the LED level every 50 ms for 2 s, as a string of 0 and 1.
led_pattern() {
    _s= _i=0
    while [ $_i -lt 40 ]; do
        read -r _v < $sim/sim_gpio3/value
        _s=$_s$_v
        usleep 50000
        _i=$((_i + 1))
    done
    echo "$_s"
}
ones() { _o=$(echo "$1" | tr -cd 1); echo ${#_o}; }
# rises PATTERN: how many 0 -> 1 steps it has.
rises() { echo "$1" | awk '{n = 0; for (i = 2; i <= length($0); i++) if (substr($0, i-1, 2) == "01") n++; print n}'; }

# The cost of one bounce (five sysfs writes), so the log says what "bounce" meant here.
t0=$(now_ms); up 0; up 0; up 0; up 0; t1=$(now_ms)
log "one bounce (five pull writes): about $(( (t1 - t0) / 4 )) ms"

# --- the daemon takes the lines -----------------------------------------------------------
start_facebox $cfg
wait_for 60 grep -q streaming /tmp/feeder.log || { cat /tmp/feeder.log; fail "the feeder did not start"; }
log "$(grep loaded /tmp/feeder.log)"
requested() { [ "$(gpioinfo "$chip" | grep -c '"facebox"')" = 4 ]; }
wait_for 20 requested || { gpioinfo "$chip"; fail "facebox did not request the 4 lines of $chip"; }
gpioinfo "$chip" | sed 's/^/    /'
ok "facebox holds REST, POSE, RECORD, LED on $chip"
status
case "$(field buttons)" in *"$chip"*) ;; *) fail "status buttons: $(field buttons)" ;; esac
wait_for 30 is state tracking || fail "not tracking within 30 s"
ok "tracking (camera $(field camera.width)x$(field camera.height), fps $(field fps))"

p_track=$(led_pattern)
log "LED tracking:    $p_track"
[ "$(ones "$p_track")" = 40 ] || fail "LED not steady on while tracking: $p_track"

# --- REST hold abandons ------------------------------------------------------------------------
press $REST
wait_for 20 calibrated 1 || fail "REST press did not start a calibration at step 1"
ok "REST press: calibrating, step 1 ($(field calibration.group))"
p_cal=$(led_pattern)
log "LED calibrating: $p_cal"
r=$(rises "$p_cal"); o=$(ones "$p_cal")
[ "$r" -ge 1 ] && [ "$o" -lt 20 ] && [ "$o" -gt 0 ] ||
    fail "LED not blinking while calibrating ($o of 40 samples on, $r blinks): $p_cal"
[ "$p_cal" != "$p_track" ] || fail "LED pattern the same while tracking and calibrating"
ok "LED: steady on while tracking, blinking ($r blinks in 2 s) while calibrating"
[ "$(field led)" = calibrating ] || fail "status led: $(field led)"

hold $REST 3500
wait_for 10 not_calibrating || fail "REST held 3.5 s did not abandon the calibration"
ok "REST hold: calibration abandoned"
[ -z "$(ls /tmp/facebox/profiles 2>/dev/null | grep '^live-')" ] ||
    fail "an abandoned calibration wrote a profile: $(ls /tmp/facebox/profiles)"

# --- REST, POSE, POSE hold (back), POSE x N -----------------------------------------------
press $REST
wait_for 20 calibrated 1 || fail "REST press did not start a calibration"
press $POSE
wait_for 20 calibrated 2 || fail "POSE press did not move to step 2"
ok "POSE press: step 2 ($(field calibration.group))"
hold $POSE 2500
wait_for 10 calibrated 1 || fail "POSE held 2.5 s did not go back to step 1 (step $(field calibration.step))"
ok "POSE hold: back to step 1 ($(field calibration.group))"
n=0
while [ $n -lt "$groups" ]; do
    n=$((n + 1))
    press $POSE
    if [ $n -lt "$groups" ]; then
        wait_for 20 calibrated $((n + 1)) || fail "POSE press $n did not move to step $((n + 1))"
    fi
done
wait_for 20 not_calibrating || fail "calibration not finished after REST and $groups POSE presses"
profile=$(ls /tmp/facebox/profiles 2>/dev/null | grep '^live-.*\.json$' | head -1)
[ -n "$profile" ] || fail "no live-*.json profile in /tmp/facebox/profiles: $(ls /tmp/facebox/profiles)"
status
[ "$(field profile.name).json" = "$profile" ] ||
    fail "active profile $(field profile.name), the new one is $profile"
ok "REST + $groups POSE presses: profile $profile written and active"
[ -z "$(field calibration.last_error)" ] || fail "calibration error: $(field calibration.last_error)"

# --- RECORD toggles a take ---------------------------------------------------------------------
press $RECORD
wait_for 10 is take.recording true || fail "RECORD press did not start a take"
id=$(field take.id)
takedir=/tmp/facebox/takes/$id
wait_for 10 test -s "$takedir/weights.csv" || fail "no $takedir/weights.csv while recording"
ok "RECORD press: take $id recording"
p_rec=$(led_pattern)
log "LED recording:   $p_rec"
o=$(ones "$p_rec")
[ "$o" -ge 28 ] && [ "$o" -lt 40 ] || fail "LED not 'on with dark blips' while recording ($o of 40 on): $p_rec"
[ "$(field led)" = recording ] || status
[ "$(field led)" = recording ] || fail "status led while recording: $(field led)"
press $RECORD
wait_for 10 is take.recording false || fail "second RECORD press did not stop the take"
[ "$(field take.state)" = complete ] || fail "take state $(field take.state) after stop"
frames=$(field take.frames)
rows=$(($(wc -l < "$takedir/weights.csv") - 1))
[ "$rows" -gt 10 ] || fail "take $id has $rows weight rows"
ok "RECORD press: take $id stopped, $frames frames, $rows rows in weights.csv"
wait_for 5 is led tracking || fail "LED state after the take: $(field led)"

facebox_alive || fail "facebox died"
stop_facebox
kill $feeder_pid 2>/dev/null
log "buttons scenario took $(( ($(now_ms) - t_start) / 1000 )) s"
