# powercut: takes and profiles on a real ext4 disk survive power cuts (SPEC section 6).
# vm: disk 256M
# vm: boots 11
#   run.sh boots the VM 11 times on the same virtio disk (ext4 with its journal, qemu
#   cache=none), mounted on /var/lib/facebox; its first contents are a profile calibrated on
#   the host (tests/vm/host/powercut-prepare.sh). Every boot but the last ends in a power cut:
#   the guest's immediate reset, without any sync (echo b > /proc/sysrq-trigger). Each cut
#   boot runs the daemon on its demo camera, records a take and cuts the power mid-take; six
#   of the ten cuts also land in a live calibration's final profile save, at its successive
#   stages (cut_plan below). Each following boot, before its own cut, checks what the disk kept:
#   - the daemon starts and recovered the cut take at this start: state "recovered" in
#     /api/takes and take.json, frames = rows, duration_s = the last row's time_s
#   - both CSVs: header, every row whole (field count, a final newline, no NUL bytes), frames
#     increasing, time_s not decreasing, the same frames row by row in both files
#   - nothing the daemon had published as synced is lost: rows >= take.frames of the
#     /api/status read before the cut (published only after each fdatasync)
#   - at most the last 0.5 s lost: every frame the daemon had processed by a read just before
#     the cut (/api/weights) and that was over 0.5 s old at the cut is recovered (to one frame
#     step, camera clock). The real loss lies between the newest frame of that read and the cut
#   - no take left "recording"; every take of an earlier boot still there with its frames
#   - the active profile (profile_dir/active) names a profile that loads: /api/status names
#     it, no profile error; every profile file loads (/api/profiles gives its created_utc); a
#     profile the daemon had reported saved before the cut is the active one after it
# The last boot only checks. Every cut's figures go to /results/figures.txt.
. /lib.sh

BOOT=${VM_BOOT:-1} BOOTS=${VM_BOOTS:-1}
DATA=/var/lib/facebox
TAKES=$DATA/takes PROFILES=$DATA/profiles
FIG=/results/figures.txt
# The daemon's log straight into the results share (9p): a power cut loses /tmp.
FACEBOX_LOG=/results/facebox.boot$BOOT.log
cfg=/results/host/powercut.toml   # tests/vm/host/powercut.toml
groups=2                          # its [[group]]s

grep -q " $DATA ext4 " /proc/mounts || fail "$DATA is not the ext4 data disk (no '# vm: disk'?)"
[ "$BOOTS" -ge 2 ] || fail "powercut needs several boots (run.sh reads '# vm: boots N')"
[ -f $cfg ] || fail "no $cfg: run.sh must run tests/vm/host/powercut-prepare.sh"

# What each cut boot does. "take PHASE": the cut PHASE ms after the daemon published a sync
# (take.frames changed in /api/status), right after the reads. "profile STAGE": a live
# calibration during the take, its final save cut at a stage of ProfileStore::saveAndActivate
# as the guest's page cache shows it, the daemon frozen (SIGSTOP) the moment it is seen so that
# the cut lands there and not some milliseconds later:
#   pose+0      the last POSE answered (its capture of capture_frames frames still runs)
#   tmp         the profile's temp file appeared (.live-*.json.tmp-*): written, fsync pending
#   renamed     a new live-*.json appeared: renamed into place, the dir's fsync pending
#   active-tmp  the active pointer's temp file appeared (.active.tmp-*)
#   active      profile_dir/active names the new profile: renamed, the dir's fsync pending
#   saved       /api/status names the new profile: saveAndActivate returned
# (or any later stage: the guest polls, and under TCG a poll can miss a file that lived a few
# ms). Where a cut really landed is judged after it, from the disk; the checks hold wherever.
cut_plan() {
    case $1 in
        1) echo "take 0" ;; 2) echo "profile pose+0" ;; 3) echo "take 150" ;;
        4) echo "profile tmp" ;; 5) echo "profile renamed" ;; 6) echo "take 300" ;;
        7) echo "profile active-tmp" ;; 8) echo "profile active" ;; 9) echo "take 400" ;;
        10) echo "profile saved" ;; *) echo "take 200" ;;
    esac
}

# up: the uptime as /proc/uptime has it (10 ms steps) into UP, without a fork.
up() { read -r UP _ < /proc/uptime; }
# profiles_on_disk / temps_on_disk: the profile files' / leftover temp files' names, one line.
profiles_on_disk() { (cd $PROFILES 2>/dev/null && ls ./*.json 2>/dev/null) | sed 's|^\./||' | tr '\n' ' '; }
temps_on_disk() { (cd $PROFILES 2>/dev/null && ls -a | grep '^\..*\.tmp-') | tr '\n' ' '; }
# new_words NOW BEFORE: the words of NOW not in BEFORE.
new_words() { for _w in $1; do case " $2 " in *" $_w "*) ;; *) printf '%s ' "$_w" ;; esac; done; }
# get PATH FILE: GET into FILE.
get() { timeout 10 wget -qO "$2" "$FACEBOX_URL$1"; }

# --- the checks of the previous cut -----------------------------------------------------------
# check_csv FILE: every row whole; prints "ROWS FIRST_FRAME LAST_FRAME LAST_TIME MAX_STEP" (the
# largest time_s step between two rows).
check_csv() {
    [ -s "$1" ] || { echo "empty or missing"; return 1; }
    [ "$(tail -c 1 "$1" | od -An -tx1 | tr -d ' ')" = 0a ] || { echo "does not end with a newline"; return 1; }
    [ "$(tr -cd '\000' < "$1" | wc -c)" = 0 ] || { echo "holds NUL bytes"; return 1; }
    awk -F, '
        NR == 1 { if ($1 != "frame" || $2 != "time_s") { print "no header (line 1: " substr($0, 1, 40) ")"; bad = 1; exit 1 }
                  nf = NF; next }
        NF != nf { print "line " NR " has " NF " fields, the header " nf; bad = 1; exit 1 }
        $1 !~ /^[0-9]+$/ || $2 !~ /^[0-9.e+-]+$/ { print "line " NR " starts \"" $1 "," $2 "\""; bad = 1; exit 1 }
        rows > 0 && $1 + 0 <= last { print "frame " $1 " after " last " (line " NR ")"; bad = 1; exit 1 }
        rows > 0 && $2 + 0 < t { print "time_s " $2 " after " t " (line " NR ")"; bad = 1; exit 1 }
        { if (rows == 0) first = $1; else if ($2 - t > step) step = $2 - t
          rows++; last = $1 + 0; t = $2 + 0 }
        END { if (!bad) print rows + 0, first + 0, last + 0, t + 0, step + 0 }' "$1"
}

check_previous_cut() {
    c=$((BOOT - 1))
    rec=/results/cut.$c
    [ -f $rec ] || fail "no record of cut $c ($rec)"
    # shellcheck disable=SC1090
    at_cut='' at_cut_active='' stop_up=''
    . $rec   # kind stage take_id old_profile before_profiles before_temps saved_profile read_up
             # (profile cuts: at_cut at_cut_active) cut_up
    d=$TAKES/$take_id
    [ -d "$d" ] || fail "cut $c: the take $take_id is gone from $TAKES"

    # The disk as the cut left it (journal replayed by the mount), before the daemon touches it.
    read -r act_file < $PROFILES/active 2>/dev/null || act_file=
    all_temps=$(temps_on_disk)
    temps=$(new_words "$all_temps" "$before_temps")
    now_profiles=$(profiles_on_disk)
    { echo "after cut $c: active=$act_file"; ls -la $PROFILES "$d"; } > /results/disk.boot$BOOT.txt 2>&1

    start_facebox $cfg
    status || fail "no status"
    # -- the take --
    [ "$(field take.recovered.0.id)" = "$take_id" ] ||
        fail "cut $c: the daemon did not recover take $take_id at this start (recovered: '$(field take.recovered.0.id)')"
    get /api/takes /tmp/takes.json || fail "GET /api/takes"
    # id state frames, one take a line (one pass of awk instead of one per field)
    awk 'BEGIN { RS = "}" } match($0, /"id": *"[^"]*"/) {
            id = substr($0, RSTART, RLENGTH); sub(/.*: *"/, "", id); sub(/"$/, "", id)
            st = ""; if (match($0, /"state": *"[^"]*"/)) { st = substr($0, RSTART, RLENGTH); sub(/.*: *"/, "", st); sub(/"$/, "", st) }
            fr = ""; if (match($0, /"frames": *[0-9]+/)) { fr = substr($0, RSTART, RLENGTH); sub(/.*: */, "", fr) }
            print id, st, fr }' /tmp/takes.json > /tmp/takes.txt
    n_takes=0 state=
    while read -r id s f; do
        [ "$s" = recording ] && fail "take $id is still \"recording\" after the daemon started"
        [ "$id" = "$take_id" ] && { state=$s; api_frames=$f; }
        # every take of an earlier boot: still there, with the frames it had when checked
        want=$(sed -n "s/^$id //p" /results/takes.txt 2>/dev/null)
        [ -z "$want" ] || [ "$f" = "$want" ] || fail "take $id had $want frames, now $f"
        n_takes=$((n_takes + 1))
    done < /tmp/takes.txt
    [ "$n_takes" = "$c" ] || fail "$n_takes takes on the disk after $c cut boots (one take each)"
    touch /results/takes.txt
    while read -r id _; do
        grep -q "^$id " /tmp/takes.txt || fail "take $id of an earlier boot is gone"
    done < /results/takes.txt
    [ "$state" = recovered ] || fail "cut $c: take $take_id is \"$state\" in /api/takes, expected \"recovered\""
    w=$(check_csv "$d/weights.csv") || fail "cut $c: weights.csv: $w"
    m=$(check_csv "$d/markers.csv") || fail "cut $c: markers.csv: $m"
    [ "$w" = "$m" ] || fail "cut $c: weights.csv ($w) and markers.csv ($m) differ (rows first last time)"
    cut -d, -f1 "$d/weights.csv" > /tmp/wf; cut -d, -f1 "$d/markers.csv" > /tmp/mf
    cmp -s /tmp/wf /tmp/mf || fail "cut $c: the two CSVs hold different frames"
    set -- $w
    rows=$1 first_frame=$2 last_frame=$3 last_t=$4 step=$5
    [ "$api_frames" = "$rows" ] || fail "cut $c: /api/takes says $api_frames frames, the CSVs hold $rows rows"
    [ "$(json_get state $d/take.json)" = recovered ] || fail "cut $c: take.json says $(json_get state $d/take.json)"
    [ "$(json_get frames $d/take.json)" = "$rows" ] || fail "cut $c: take.json frames $(json_get frames $d/take.json), rows $rows"
    awk -v a="$(json_get duration_s $d/take.json)" -v b="$last_t" 'BEGIN { exit !(a - b < 0.0015 && b - a < 0.0015) }' ||
        fail "cut $c: take.json duration_s $(json_get duration_s $d/take.json), last row $last_t"
    # Nothing the daemon said it had synced is lost.
    synced=$(json_get take.frames /results/cut.$c.status.json)
    [ "$rows" -ge "$synced" ] ||
        fail "cut $c: $rows rows recovered, but the daemon had published $synced frames synced before the cut"
    # The loss on the camera clock (CLOCK_MONOTONIC, the guest's uptime): the anchor, a frame
    # read ~1 s before the cut and long synced, ties the take's time_s to that clock. The real
    # loss lies between lo (to the newest frame the daemon had processed at the read) and hi
    # (to the cut). The promise, at most the last 0.5 s: every frame processed by the read
    # that was over 0.5 s old at the cut is recovered, so the last recovered row is at most
    # one frame step before min(that frame, the cut - 0.5 s); "beyond" is by how much not.
    a_frame=$(json_get frame /results/cut.$c.anchor.json)
    a_ts=$(json_get timestamp_ns /results/cut.$c.anchor.json)
    a_t=$(awk -F, -v f="$a_frame" 'NR > 1 && $1 == f { print $2; exit }' "$d/weights.csv")
    [ -n "$a_t" ] || fail "cut $c: the anchor frame $a_frame (read well before the cut) is not in the take (frames $first_frame..$last_frame)"
    # a frozen daemon's cut is when it was frozen (taken just before: never later than that)
    [ -n "$stop_up" ] && cut_up=$stop_up
    r_frame=$(json_get frame /results/cut.$c.weights.json)
    r_ts=$(json_get timestamp_ns /results/cut.$c.weights.json)
    set -- $(awk -v a_ts="$a_ts" -v a_t="$a_t" -v last_t="$last_t" -v r_ts="$r_ts" -v cut="$cut_up" -v rd="$read_up" \
                 -v rows="$rows" -v step="$step" 'BEGIN {
        last = a_ts / 1e9 - a_t + last_t          # the last recovered row, on the camera clock
        lo = (r_ts / 1e9 - last) * 1000           # to the newest frame processed at the read
        hi = (cut + 0.01 - last) * 1000           # to the cut (uptime has 10 ms steps)
        owed = lo; if ((cut - last) * 1000 - 500 < owed) owed = (cut - last) * 1000 - 500
        beyond = owed - step * 1000; if (beyond < 0) beyond = 0
        fps = last_t > 0 ? (rows - 1) / last_t : 0
        printf "%d %d %d %.1f %d\n", lo + (lo < 0 ? -0.5 : 0.5), hi + 0.5, (cut + 0.01 - rd) * 1000 + 0.5, fps, beyond + 0.5 }')
    lo=$1 hi=$2 age=$3 take_fps=$4 beyond=$5
    lost_frames=$((r_frame - last_frame))
    at_read=$((r_frame - first_frame + 1))
    # -- the profile --
    [ -n "$act_file" ] || fail "cut $c: $PROFILES/active is missing or empty"
    act=${act_file%.json}
    [ -f "$PROFILES/$act_file" ] || fail "cut $c: active names $act_file, which is not in $PROFILES"
    [ "$(field profile.name)" = "$act" ] ||
        fail "cut $c: the daemon runs profile '$(field profile.name)', active names $act_file ($(field profile.error))"
    [ -z "$(field profile.error)" ] || fail "cut $c: profile error: $(field profile.error)"
    get /api/profiles /tmp/profiles.json || fail "GET /api/profiles"
    for f in $now_profiles; do
        # {"name": "...", "created_utc": "...", ...}: an unreadable profile has an empty date
        grep -q "\"name\": *\"${f%.json}\", *\"created_utc\": *\"[0-9]" /tmp/profiles.json ||
            grep -q "\"created_utc\": *\"[0-9][^\"]*\", *\"name\": *\"${f%.json}\"" /tmp/profiles.json ||
            { cat /tmp/profiles.json; fail "cut $c: profile $f does not load (not valid JSON, or not a profile)"; }
    done
    landing=-
    if [ "$kind" = profile ]; then
        new=$(new_words "$now_profiles" "$before_profiles")
        [ -z "$saved_profile" ] || [ "$act" = "$saved_profile" ] ||
            fail "cut $c: the daemon had reported profile $saved_profile saved and active before the cut; active is now $act_file"
        # what the guest's page cache held when the daemon was frozen for the cut
        seen_new=
        for f in $at_cut; do
            f=${f##*/}
            case $f in *'*'*) continue ;; esac   # a glob that matched nothing
            case " $before_profiles $before_temps active " in *" $f "*) ;; *) seen_new="$seen_new$f " ;; esac
        done
        seen_at="at the cut the guest saw ${seen_new:-nothing new}, active=${at_cut_active%.json}"
        if [ "$act" != "$old_profile" ]; then landing="after the save: new profile $act active"
        elif [ -n "$new" ]; then landing="during the save: new ${new% } on the disk, $act still active"
        elif [ -n "$temps" ]; then landing="during the save: only a temp file (${temps% }), $act still active"
        else landing="before the save: nothing new on the disk, $act still active"
        fi
    fi
    echo "$take_id $rows" >> /results/takes.txt
    judged=ok
    [ "$beyond" = 0 ] || judged="LOST FRAMES OLDER THAN 0.5 s (by $beyond ms)"
    [ "$kind" = profile ] && landing="$landing ($seen_at)"
    line=$(printf 'cut %2d %-18s take: %3d frames at the read (%3d synced), %3d recovered, %2d lost: %4d..%3d ms (read %4d ms before the cut; %s fps) %s; profile: %s' \
        "$c" "$kind $stage" "$at_read" "$synced" "$rows" "$lost_frames" "$lo" "$hi" "$age" "$take_fps" "$judged" "$landing")
    echo "$line" >> $FIG
    log "$line"
    [ "$judged" = ok ] ||
        fail "cut $c: frames the daemon had processed, over 0.5 s old at the cut, are lost ($beyond ms of them beyond one frame; the last recovered row is $lo ms before the newest frame processed at the read, $hi ms before the cut)"
    [ -z "$all_temps" ] || log "temp files left in $PROFILES by cut saves: $all_temps"
    ok "cut $c: take $take_id recovered whole, active profile $act loads"
}

# --- this boot's cut ---------------------------------------------------------------------------
# wait_capture STEP: the calibration reached STEP (active, not capturing); fails on an error.
wait_capture() {
    _step=$1
    wait_for 30 eval 'status && [ "$(field calibration.capturing)" = false ] &&
        { [ "$(field calibration.step)" = "$_step" ] || [ -n "$(field calibration.last_error)" ]; }' ||
        fail "calibration did not reach step $_step within 30 s (step $(field calibration.step))"
    [ -z "$(field calibration.last_error)" ] || fail "calibration: $(field calibration.last_error)"
}
# reads: the status, then the newest frame (the fresher) into the results share; the start of
# the reads in read_up.
reads() {
    up; echo "read_up=$UP" >> $REC
    get /api/status /results/cut.$BOOT.status.json || fail "GET /api/status"
    get /api/weights /results/cut.$BOOT.weights.json || fail "GET /api/weights"
}
# power_cut: the immediate reset. /results is 9p without a cache: what was written there is in
# the host's file already. A `sync` would flush the disk under test as well, so none.
power_cut() {
    up; echo "cut_up=$UP" >> $REC
    echo b > /proc/sysrq-trigger
    sleep 10
    fail "sysrq b did not reset the VM"
}
# seen STAGE: the save reached STAGE or a later one, as the guest's page cache shows it (a poll
# can miss a temp file that lived a few ms). Globs, read and case only (no fork); files left
# by earlier cuts (before_t, before) do not count.
new_tmp() { for _f in $PROFILES/.live-*.json.tmp-*; do
                [ -e "$_f" ] && case " $before_t " in *" ${_f##*/} "*) ;; *) return 0 ;; esac
            done; return 1; }
new_json() { for _f in $PROFILES/live-*.json; do
                 [ -e "$_f" ] && case " $before " in *" ${_f##*/} "*) ;; *) return 0 ;; esac
             done; return 1; }
new_active_tmp() { for _f in $PROFILES/.active.tmp-*; do
                       [ -e "$_f" ] && case " $before_t " in *" ${_f##*/} "*) ;; *) return 0 ;; esac
                   done; return 1; }
active_moved() { read -r _a < $PROFILES/active && [ "${_a%.json}" != "$old_profile" ]; }
seen() {
    case $1 in
        tmp) new_tmp || new_json || new_active_tmp || active_moved ;;
        renamed) new_json || active_moved ;;
        active-tmp) new_active_tmp || active_moved ;;
        active) active_moved ;;
    esac
}

make_cut() {
    set -- $(cut_plan $BOOT)
    kind=$1 stage=$2
    REC=/results/cut.$BOOT
    old_profile=$(field profile.name)
    before=$(profiles_on_disk) before_t=$(temps_on_disk)
    post /api/takes/start '{"name": "cut-'$BOOT'"}' > /tmp/start.json || fail "POST /api/takes/start"
    take_id=$(json_get take.id /tmp/start.json) || fail "no take id in $(cat /tmp/start.json)"
    { echo "kind=$kind stage=$stage take_id=$take_id"
      echo "old_profile='$old_profile' before_profiles='$before' before_temps='$before_t' saved_profile=''"; } > $REC
    log "cut $BOOT ($kind $stage): take $take_id recording"
    sleep 1
    get /api/weights /results/cut.$BOOT.anchor.json || fail "GET /api/weights"
    if [ "$kind" = take ]; then
        sleep 1
        # A sync was just published when take.frames changes; then PHASE ms on.
        status; f0=$(field take.frames)
        wait_for 5 eval 'status && [ "$(field take.frames)" != "$f0" ]' || fail "take.frames stuck at $f0"
        [ "$stage" -gt 0 ] && usleep $((stage * 1000))
        reads
        power_cut
    fi
    # A live calibration whose final save is cut.
    post /api/calibration/rest > /dev/null || fail "POST rest"
    wait_capture 1
    g=1
    while [ $g -lt $groups ]; do
        post /api/calibration/pose > /dev/null || fail "POST pose $g"
        g=$((g + 1))
        wait_capture $g
    done
    reads
    post /api/calibration/pose > /dev/null || fail "POST the last pose"
    case $stage in
        pose+0) ;;
        saved) wait_for 10 eval 'status && [ "$(field profile.name)" != "$old_profile" ]' ||
                   fail "the daemon did not report the new profile within 10 s"
               echo "saved_profile='$(field profile.name)'" >> $REC ;;
        *) up; _end=$(( ${UP%.*} + 10 ))
           until seen $stage; do
               up; [ "${UP%.*}" -lt $_end ] || fail "the save did not reach stage $stage within 10 s"
           done ;;
    esac
    up; echo "stop_up=$UP" >> $REC   # the daemon's own end: it can sync nothing after this
    kill -STOP "$FACEBOX_PID"
    # What the guest's page cache shows at the cut (globs and read: no fork).
    set -- $PROFILES/.[!.]* $PROFILES/*
    read -r _a < $PROFILES/active
    echo "at_cut='${*}' at_cut_active='$_a'" >> $REC
    power_cut
}

log "boot $BOOT of $BOOTS: $(dmesg | grep -c 'EXT4-fs (vd.): recovery complete') journal recovery, $(df -k $DATA | awk 'NR == 2 {print $3}') kB used on $DATA"
if [ "$BOOT" -gt 1 ]; then
    check_previous_cut
else
    start_facebox $cfg
fi
if [ "$BOOT" -lt "$BOOTS" ]; then
    # The demo camera builds its scene when it opens (~10 s under TCG, while the checks ran).
    wait_for 60 eval 'status && [ "$(field camera.state)" = streaming ] && [ "$(field frames)" -gt 0 ]' ||
        fail "the demo camera is not streaming after 60 s ($(field camera.error))"
    log "demo camera streaming: $(field camera.width)x$(field camera.height)"
    make_cut
fi
stop_facebox
echo "--- every cut (figures.txt) ---"
cat $FIG
# Where the profile cuts landed. "pose+0" cannot land later than before the save (the capture
# still needs capture_frames frames) nor "saved" earlier than after it: those two are checked.
# The stages in between land during the save unless the guest reacts slower than one fsync.
grep -q "profile: before the save" $FIG || fail "no profile cut landed before the save (pose+0 should)"
grep -q "profile: after the save" $FIG || fail "no profile cut landed after the save (saved should)"
grep -q "profile: during the save" $FIG || log "warning: no profile cut landed during the save this time"
