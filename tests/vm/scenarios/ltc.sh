# ltc: timecode from LTC through a real ALSA capture (issue 14).
#   - snd-aloop, ALSA's loopback card: aplay plays a libltc-encoded WAV (30 fps LTC from
#     10:00:00:00, made on the host by tests/vm/host/ltc-prepare.sh) into its playback side,
#     the daemon captures the other side ([timecode] source = "ltc",
#     ltc_device = "plughw:Loopback,1,0"); the camera is vivid's webcam
#   - before the LTC: not locked, the clock used, a warning naming the device
#   - with it: locked within 10 s; the status's timecode is 10:00:00:00 + the time since aplay
#     started (within 1.5 s: aplay's start under TCG), it advances as the guest's monotonic
#     clock does (within 0.3 s over ~4 s), the latest frame's timecode (/api/weights) agrees,
#     and the LTC - clock offset is reported and matches the guest's clock (within 2 s)
#   - the WAV ends: "not locked" within 3 s, the clock used again, the warning says so
. /lib.sh

h=/results/host
[ -f $h/ltc.wav ] || fail "no $h/ltc.wav: run.sh must run tests/vm/host/ltc-prepare.sh first"
modprobe snd-aloop pcm_substreams=1 || fail "modprobe snd-aloop"
grep -q Loopback /proc/asound/cards || fail "no Loopback card: $(cat /proc/asound/cards)"
log "sound cards: $(tr -s ' \n' ' ' < /proc/asound/cards)"
modprobe vivid n_devs=1 node_types=0x1 input_types=0x0 num_inputs=1 || fail "modprobe vivid"
dev=$(video_node 'vivid-*-vid-cap') || fail "no vivid capture node"

cfg=/tmp/ltc.toml
{
    facebox_config "v4l2:$dev" 1280 720 12.5 YUYV
    printf '\n[timecode]\nrate = 30\nsource = "ltc"\nltc_device = "plughw:Loopback,1,0"\nltc_sample_rate = 48000\n'
} > $cfg
start_facebox $cfg
wait_for 30 is camera.state streaming || fail "camera not streaming within 30 s"

# "hh:mm:ss:ff" at 30 fps -> milliseconds of the day.
tc_ms() { echo "$1" | awk -F: '{printf "%d\n", (($1 * 60 + $2) * 60 + $3) * 1000 + $4 * 1000 / 30}'; }

status
[ "$(field timecode.source)" = ltc ] || fail "timecode.source $(field timecode.source)"
[ "$(field timecode.ltc.locked)" = false ] || fail "locked before any LTC"
[ "$(field timecode.using)" = clock ] || fail "using $(field timecode.using) before any LTC"
field timecode.warning | grep -q "plughw:Loopback,1,0" || fail "no LTC warning: $(field timecode.warning)"
ok "no LTC yet: $(field timecode.warning)"

aplay -q -D hw:Loopback,0,0 $h/ltc.wav > /tmp/aplay.log 2>&1 &
aplay_pid=$!
t_play=$(now_ms)
wait_for 10 is timecode.ltc.locked true || fail "LTC not locked within 10 s: $(cat /tmp/aplay.log) $(field timecode.ltc.error)"
[ "$(field timecode.using)" = ltc ] || fail "locked but using $(field timecode.using)"
ok "locked after $(( $(now_ms) - t_play )) ms, LTC rate $(field timecode.ltc.rate)"

# Twice, ~4 s apart: where the timecode is against aplay's start, and how fast it runs.
a0=$(now_ms); status; a1=$(now_ms); date1=$(date +%s); tc1=$(field timecode.current)
off1=$(field timecode.ltc.offset_ms)
sleep 4
b0=$(now_ms); status; b1=$(now_ms); tc2=$(field timecode.current)
[ "$(field timecode.ltc.locked)" = true ] || fail "LTC lost while playing"
timeout 10 wget -qO /tmp/weights.json "$FACEBOX_URL/api/weights" || fail "/api/weights"
w1=$(now_ms)
tcw=$(json_get timecode /tmp/weights.json) || fail "no timecode in /api/weights"
t1=$(( (a0 + a1) / 2 )); t2=$(( (b0 + b1) / 2 ))
m1=$(tc_ms "$tc1"); m2=$(tc_ms "$tc2"); mw=$(tc_ms "$tcw")
start=$(tc_ms 10:00:00:00)
at=$(( m1 - start - (t1 - t_play) ))
run=$(( (m2 - m1) - (t2 - t1) ))
frame_lag=$(( m2 - mw + (w1 - b1) ))
log "timecode $tc1 at +$((t1 - t_play)) ms after aplay ($at ms off), $tc2 after $((t2 - t1)) ms ($run ms off), latest frame $tcw"
[ ${at#-} -le 1500 ] || fail "timecode $tc1 is $at ms off 10:00:00:00 + the time since aplay started"
[ ${run#-} -le 300 ] || fail "timecode ran $((m2 - m1)) ms in $((t2 - t1)) ms"
[ ${frame_lag#-} -le 1000 ] || fail "the latest frame's timecode $tcw is $frame_lag ms off the status's $tc2"
# LTC - clock: the LTC time of day minus the guest's local time of day, as the box says.
case $off1 in ''|null) fail "no LTC offset while locked" ;; esac
now_tod=$(( date1 % 86400 ))  # the guest runs in UTC; whole seconds, hence 2 s
# (wrapped into [-12 h, 12 h) as the box does; the shell's % keeps a negative sign, so shift first)
off_guess=$(( (m1 - now_tod * 1000 + 86400000 + 43200000) % 86400000 - 43200000 ))
off_box=$(echo "$off1" | awk '{printf "%d\n", $1}')
d=$(( off_box - off_guess ))
log "LTC - clock offset: box $off_box ms, from date $off_guess ms"
[ ${d#-} -le 2000 ] || fail "LTC offset $off_box ms, date says $off_guess ms"
ok "timecode follows the LTC: $tc1 -> $tc2, frames $tcw, offset $off1 ms"

wait $aplay_pid || fail "aplay failed: $(cat /tmp/aplay.log)"
t_end=$(now_ms)
wait_for 3 is timecode.ltc.locked false || fail "still locked 3 s after the LTC ended"
[ "$(field timecode.using)" = clock ] || fail "LTC lost but using $(field timecode.using)"
field timecode.warning | grep -q "LTC lost" || fail "no LTC lost warning: $(field timecode.warning)"
ok "LTC ended: unlocked after $(( $(now_ms) - t_end )) ms, $(field timecode.warning)"
stop_facebox
