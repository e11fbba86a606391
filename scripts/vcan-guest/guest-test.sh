#!/bin/sh
# The vcan closed-loop test. Runs inside the QEMU guest (from /init, busybox sh) and natively on a
# desktop that has vcan (see README.md):
#
#   sh scripts/vcan-guest/guest-test.sh --iface vcan0 --bin target/release \
#      --scenario hil-configs/ems-mg.toml --out /tmp/vcan-test
#
# Full mode:
#   * `candump -L <iface>` records the whole bus in the background (a real can-utils peer);
#   * run A, CAN FD (BRS): `host-sim run <scenario> --link can:<iface>` emulates the amplifiers
#     and the accelerometer node and starts `maglev-ctl --link can:<iface>` itself; while it runs,
#     `cansend` replays an amplifier frame already seen on the bus (a stale sequence counter) and
#     sends a copy with one payload byte flipped (checksum mismatch = corrupt);
#   * run B, classic CAN: the same with `--external-controller`, maglev-ctl started by this script,
#     and a live parameter change (`--param-at 300:controller.gap.bandwidth_hz=1.5`: the gap law
#     redesigned, its changed items sent as PARAM_ITEM frames, PARAM_COMMIT for a later tick);
#     host-sim checks the controller's PARAM_ACK (tick and digest; else it fails), and
#     maglev-ctl must count params_applied=1, param_rejected=0;
#   * checks: both runs exit 0, no contact / gap event, the controller counted >= 1 stale and
#     >= 1 corrupt frame in run A and kept levitating (gap_min_m > 0), counted nothing in the
#     clean run B, every candump line has the -L format, and candump (a real peer) saw exactly
#     the frames host-sim logged with --can-log. Prints `VCAN-GUEST-FIGURE:` lines (ticks/s over vcan) and, in the guest, the
#     candump log as gzip+base64 between markers for run.sh to decode with the DBC on the host.
#   * run C: maglev-ctl is killed mid-run; host-sim must fail with an error naming the link and
#     the dead peer and keep a failed summary.json on disk;
#   * run E: a bus-off error frame on the bus; host-sim must fail with a bus-off error;
#   * run F: an external maglev-ctl with another controller.kp; both sides must refuse to start
#     (configuration handshake) with an error naming controller.kp, before any tick;
#   * run G: `host-sim faults --links can:<iface>`, three of the matrix's plant-side cases, one
#     check per verdict;
#   * run D: realtime 1 kHz over vcan, a benchmark line only.
# Smoke mode (--mode smoke): only candump/cansend round trips of a classic and an FD+BRS frame.
# Exit status 0 = pass.
set -u
IFACE=vcan0 BIN=. SCEN=scenario.toml OUT=/tmp/vcan-test MODE=full GUEST=0 TIMING=
while [ $# -gt 0 ]; do
  case "$1" in
    --iface) IFACE=$2; shift ;;
    --bin) BIN=$2; shift ;;
    --scenario) SCEN=$2; shift ;;
    --out) OUT=$2; shift ;;
    --mode) MODE=$2; shift ;;
    --guest) GUEST=1 ;;
    --timing) TIMING=$2; shift ;;
    *) echo "guest-test: unknown argument $1"; exit 2 ;;
  esac
  shift
done
# Runs A, C and E act on the bus while the loop runs. In the guest (TCG) a lockstep run lasts
# seconds; on a real kernel it is over in a blink, so there they are paced at 1 kHz (realtime).
[ -n "$TIMING" ] || { [ "$GUEST" = 1 ] && TIMING=lockstep || TIMING=realtime; }
FAILS=0 PASSES=0
fail() { echo "guest-test: FAIL: $*"; FAILS=$((FAILS + 1)); }
ok() { echo "guest-test: ok: $*"; PASSES=$((PASSES + 1)); }
now_ms() { awk '{printf "%d", $1 * 1000}' /proc/uptime; }
# Microsecond naps (busybox usleep in the guest; fractional sleep elsewhere).
nap() { usleep "$1" 2>/dev/null || sleep "$(awk -v u="$1" 'BEGIN { print u / 1e6 }')"; }
# inject.awk needs xor/and/lshift: busybox awk or gawk (mawk has none).
if command -v gawk >/dev/null 2>&1; then BITAWK=gawk
elif busybox awk 'BEGIN { exit xor(1, 1) }' 2>/dev/null; then BITAWK="busybox awk"
else BITAWK=awk; fi
mkdir -p "$OUT"
[ -e "/sys/class/net/$IFACE" ] || { echo "guest-test: FAIL: interface $IFACE missing (see scripts/vcan-guest/README.md)"; exit 1; }

# Every line of a candump -L log: `(seconds.micro) iface ID#HEX` or `ID##<flags>HEX` (FD).
check_log_format() {
  bad=$(grep -cvE "^\([0-9]+\.[0-9]{6}\) $IFACE ([0-9A-F]{3}|[0-9A-F]{8})(#([0-9A-F]{2}){0,8}|##[0-9A-F]([0-9A-F]{2}){0,64})$" "$1")
  total=$(wc -l < "$1")
  if [ "$total" -gt 0 ] && [ "$bad" = 0 ]; then ok "$1: $total lines in candump -L format"; else fail "$1: $bad of $total lines not in candump -L format"; fi
}

dump_out() { # $1 = name in the console, $2 = file
  [ "$GUEST" = 1 ] || return 0
  echo "=== CANDUMP-BEGIN $1 ==="
  gzip -9 -c "$2" | base64
  echo "=== CANDUMP-END $1 ==="
}

start_candump() {
  candump -L "$IFACE" > "$1" 2> "$1.err" &
  CANDUMP_PID=$!
  sleep 1
}
stop_candump() {
  sleep 1
  kill "$CANDUMP_PID" 2>/dev/null
  wait "$CANDUMP_PID" 2>/dev/null
}

if [ "$MODE" = smoke ]; then
  start_candump "$OUT/smoke.log"
  cansend "$IFACE" 123#DEADBEEF0102 || fail "cansend classic"
  cansend "$IFACE" 1A5##1000102030405060708090A0B0C0D0E0F || fail "cansend FD+BRS"
  cansend "$IFACE" 12345678##3AABB || fail "cansend FD extended BRS+ESI"
  stop_candump
  cat "$OUT/smoke.log"
  grep -q " $IFACE 123#DEADBEEF0102\$" "$OUT/smoke.log" && ok "classic frame seen" || fail "classic frame not seen"
  grep -qE " $IFACE 1A5##[15]000102030405060708090A0B0C0D0E0F\$" "$OUT/smoke.log" && ok "FD+BRS frame seen" || fail "FD frame not seen"
  check_log_format "$OUT/smoke.log"
  dump_out smoke.log "$OUT/smoke.log"
  [ "$FAILS" = 0 ]
  exit $?
fi

# ---- full mode ---------------------------------------------------------------------------------
HS="$BIN/host-sim" CTL="$BIN/maglev-ctl"
for b in "$HS" "$CTL"; do [ -x "$b" ] || { echo "guest-test: FAIL: $b missing"; exit 1; }; done
[ -f "$SCEN" ] || { echo "guest-test: FAIL: scenario $SCEN missing"; exit 1; }
# The same scenario in both bus modes (both sides read the file, so both agree on the mode).
grep -qE '^fd *= *(true|false)' "$SCEN" || { echo "guest-test: FAIL: $SCEN has no [can] fd = line"; exit 1; }
sed -E 's/^fd *= *(true|false)/fd = true/' "$SCEN" > "$OUT/scenario-fd.toml"
sed -E 's/^fd *= *(true|false)/fd = false/' "$SCEN" > "$OUT/scenario-classic.toml"

# A field of summary.json (numbers and booleans; busybox has no jq).
json_num() { tr -d ' \n' < "$1" | sed -n "s/.*\"$2\":\([-0-9.eE+a-z]*\).*/\1/p" | head -1; }
# A counter of maglev-ctl's closing line `maglev-ctl: can counters lost=.. repeated=.. stale=.. corrupt=..`.
ctl_counter() { grep -a 'maglev-ctl: can counters' "$1" | tail -1 | sed -n "s/.* $2=\([0-9]*\).*/\1/p"; }

check_run() { # $1 = name, $2 = out dir, $3 = host-sim rc, $4 = log with maglev-ctl's output
  if [ "$3" != 0 ]; then
    fail "$1: host-sim exited $3"; tail -20 "$2.out"; dmesg | tail -5
    [ -s "$2/summary.json" ] && head -c 1500 "$2/summary.json"
    return
  fi
  sum="$2/summary.json"
  [ -s "$sum" ] || { fail "$1: no summary.json"; return; }
  ticks=$(json_num "$sum" ticks); wall=$(json_num "$sum" wall_s); gmin=$(json_num "$sum" gap_min_m)
  gmax=$(json_num "$sum" gap_max_m)
  echo "guest-test: $1: ticks=$ticks wall_s=$wall gap_min_m=$gmin gap_max_m=$gmax"
  awk -v g="$gmin" 'BEGIN { exit !(g > 0.0) }' && ok "$1: levitating (gap_min_m $gmin > 0)" || fail "$1: gap_min_m = '$gmin'"
  if tr -d ' \n' < "$sum" | grep -qi '"contact'; then fail "$1: contact event in summary"; else ok "$1: no contact event"; fi
  md=$(tr -d ' \n' < "$sum" | sed -n 's/.*"mode":"\([a-z]*\)".*/\1/p')
  awk -v t="$ticks" -v w="$wall" -v n="$1" -v m="$md" 'BEGIN { if (w > 0) printf "VCAN-GUEST-FIGURE: %s %s_ticks_per_s=%.0f ticks=%d wall_s=%.3f\n", n, m, t / w, t, w }'
  [ "$1" = fd ] && FD_RATE=$(awk -v t="$ticks" -v w="$wall" 'BEGIN { if (w > 0) printf "%.0f", t / w }')
  grep -a 'maglev-ctl: can counters' "$4" | tail -1 | sed 's/^/guest-test: /'
}

# Run A: CAN FD + BRS, lockstep, host-sim starts maglev-ctl; cansend injects two bad frames.
echo "guest-test: run A (CAN FD, $TIMING, host-sim starts maglev-ctl)"
start_candump "$OUT/candump-fd.log"
t0=$(now_ms)
"$HS" run "$OUT/scenario-fd.toml" --link "can:$IFACE" --mode "$TIMING" --out "$OUT/fd" \
  --can-log "$OUT/fd-host.log" > "$OUT/fd.out" 2>&1 &
HS_PID=$!
# Once the loop has run a few hundred ticks, pause host-sim between two ticks (SIGSTOP: the
# controller has answered the last tick and the bus is quiet), take the newest amplifier frame
# on the bus and send (inject.awk) a copy with its sequence counter 5 ticks back and a valid
# CRC (stale) and a copy with payload byte 5 flipped (corrupt: CRC mismatch), then resume it.
# Pausing makes the frame's age exact: without it the shell's latency under TCG (~100 ticks)
# can push an "old" 8-bit counter into the window of future ticks.
HERE_DIR=$(dirname "$0")
waited=0 injected=0
while kill -0 "$HS_PID" 2>/dev/null && [ "$waited" -lt 1500 ]; do
  n=$(tail -n 4 "$OUT/candump-fd.log" | grep -c " $IFACE 170##")
  lines=$(wc -l < "$OUT/candump-fd.log")
  if [ "$n" -ge 1 ] && [ "$lines" -ge 600 ]; then
    kill -STOP "$HS_PID"; nap 50000
    tail -n 8 "$OUT/candump-fd.log" | $BITAWK -v AGE=5 -f "$HERE_DIR/inject.awk" > "$OUT/injected.txt" || {
      fail "inject.awk failed: $(cat "$OUT/injected.txt")"; kill -CONT "$HS_PID"; break; }
    stale=$(awk '$1 == "stale" {print $2}' "$OUT/injected.txt")
    bad=$(awk '$1 == "corrupt" {print $2}' "$OUT/injected.txt")
    cansend "$IFACE" "$stale" && cansend "$IFACE" "$bad" && injected=1
    nap 50000; kill -CONT "$HS_PID"
    echo "guest-test: injected stale $stale"
    echo "guest-test: injected corrupt $bad"
    break
  fi
  nap 10000; waited=$((waited + 1))
done
wait "$HS_PID"; rc=$?
echo "guest-test: run A took $(( $(now_ms) - t0 )) ms"
stop_candump
check_run fd "$OUT/fd" "$rc" "$OUT/fd.out"
[ "$injected" = 1 ] && ok "fd: injected a stale and a corrupt frame" || fail "fd: run ended before the injection"
st=$(ctl_counter "$OUT/fd.out" stale); co=$(ctl_counter "$OUT/fd.out" corrupt)
[ "${st:-0}" -ge 1 ] && ok "fd: controller counted stale=$st" || fail "fd: controller stale counter '${st}'"
[ "${co:-0}" -ge 1 ] && ok "fd: controller counted corrupt=$co" || fail "fd: controller corrupt counter '${co}'"

# Run B: classic CAN, maglev-ctl started here, host-sim with --external-controller.
echo "guest-test: run B (classic CAN, external maglev-ctl)"
start_candump "$OUT/candump-classic.log"
"$CTL" --link "can:$IFACE" --scenario "$OUT/scenario-classic.toml" > "$OUT/classic-ctl.out" 2>&1 &
CTL_PID=$!
t0=$(now_ms)
"$HS" run "$OUT/scenario-classic.toml" --link "can:$IFACE" --external-controller --mode lockstep \
  --param-at 300:controller.gap.bandwidth_hz=1.5 \
  --out "$OUT/classic" --can-log "$OUT/classic-host.log" > "$OUT/classic.out" 2>&1
rc=$?
echo "guest-test: run B took $(( $(now_ms) - t0 )) ms"
kill -TERM "$CTL_PID" 2>/dev/null; wait "$CTL_PID"; crc=$?
[ "$crc" = 0 ] && ok "classic: maglev-ctl stopped cleanly" || { fail "classic: maglev-ctl exited $crc"; tail -5 "$OUT/classic-ctl.out"; }
check_run classic "$OUT/classic" "$rc" "$OUT/classic-ctl.out"
for c in lost repeated stale corrupt; do
  v=$(ctl_counter "$OUT/classic-ctl.out" $c)
  [ "$v" = 0 ] && ok "classic: controller $c=0" || fail "classic: controller $c='$v' on a clean bus"
done
pa=$(ctl_counter "$OUT/classic-ctl.out" params_applied); pr=$(ctl_counter "$OUT/classic-ctl.out" param_rejected)
[ "$pa" = 1 ] && [ "$pr" = 0 ] && ok "classic: live parameter change applied over vcan (params_applied=$pa, param_rejected=$pr)" ||
  fail "classic: live parameter change: params_applied='$pa' param_rejected='$pr'"

stop_candump

# Run C: the controller dies mid-run (SIGKILL): host-sim must stop with a clear error naming the
# link, within the peer timeout, and keep what it recorded on disk.
echo "guest-test: run C (CAN FD, maglev-ctl killed mid-run)"
"$HS" run "$OUT/scenario-fd.toml" --link "can:$IFACE" --mode "$TIMING" --out "$OUT/killed" \
  > "$OUT/killed.out" 2>&1 &
HS_PID=$!
waited=0 killed=0
while kill -0 "$HS_PID" 2>/dev/null && [ "$waited" -lt 1500 ]; do
  c=$(pidof maglev-ctl || true)
  if [ -n "$c" ] && [ -s "$OUT/killed.out" ] && grep -q "ready, waiting for the plant" "$OUT/killed.out"; then
    nap 300000; kill -KILL $c && killed=1; break
  fi
  nap 10000; waited=$((waited + 1))
done
t0=$(now_ms)
wait "$HS_PID"; rc=$?
echo "guest-test: run C: host-sim ended $(( $(now_ms) - t0 )) ms after the kill, rc $rc"
tail -2 "$OUT/killed.out"
[ "$killed" = 1 ] || fail "killed: maglev-ctl was not found to kill"
[ "$rc" != 0 ] && ok "killed: host-sim failed (rc $rc)" || fail "killed: host-sim exited 0 without its controller"
grep -q "link can:$IFACE: controller peer is dead" "$OUT/killed.out" && ok "killed: error names the link and the dead peer" ||
  fail "killed: no dead-peer error naming can:$IFACE"
if [ -s "$OUT/killed/summary.json" ] && tr -d ' \n' < "$OUT/killed/summary.json" | grep -q '"status":"failed"'; then
  ok "killed: summary.json kept on disk, status failed, ticks $(json_num "$OUT/killed/summary.json" ticks)"
else
  fail "killed: no failed summary.json on disk"
fi

# Run E: a bus-off error frame (CAN_ERR_FLAG | CAN_ERR_BUSOFF, as a controller driver reports
# it) appears on the bus mid-run: host-sim must stop with an error naming the link and bus-off.
echo "guest-test: run E (CAN FD, bus-off error frame mid-run)"
"$HS" run "$OUT/scenario-fd.toml" --link "can:$IFACE" --mode "$TIMING" --out "$OUT/busoff" \
  > "$OUT/busoff.out" 2>&1 &
HS_PID=$!
waited=0 sent=0
while kill -0 "$HS_PID" 2>/dev/null && [ "$waited" -lt 1500 ]; do
  if grep -q "ready, waiting for the plant" "$OUT/busoff.out" 2>/dev/null; then
    nap 300000; cansend "$IFACE" 20000040#0000000000000000 && sent=1; break
  fi
  nap 10000; waited=$((waited + 1))
done
wait "$HS_PID"; rc=$?
tail -1 "$OUT/busoff.out"
[ "$sent" = 1 ] || fail "busoff: could not send the error frame"
if grep -q "link can:$IFACE: .*went bus-off" "$OUT/busoff.out"; then
  ok "busoff: host-sim stopped with a bus-off error naming the link (rc $rc)"
else
  fail "busoff: no bus-off error (rc $rc)"
fi

# Run F: an external maglev-ctl started with other gains (controller.kp): the configuration
# handshake (CAN ids 0x700-0x703) must make both sides refuse to start, before any tick, with
# an error naming the differing item.
echo "guest-test: run F (classic CAN, external maglev-ctl with another controller.kp)"
awk '{ print } /^\[controller\]/ { print "kp = 2.5" }' "$OUT/scenario-classic.toml" > "$OUT/scenario-kp.toml"
"$CTL" --link "can:$IFACE" --scenario "$OUT/scenario-kp.toml" > "$OUT/mismatch-ctl.out" 2>&1 &
CTL_PID=$!
"$HS" run "$OUT/scenario-classic.toml" --link "can:$IFACE" --external-controller --mode lockstep \
  --out "$OUT/mismatch" > "$OUT/mismatch.out" 2>&1
rc=$?
wait "$CTL_PID"; crc=$?
tail -1 "$OUT/mismatch.out"; tail -2 "$OUT/mismatch-ctl.out"
if [ "$rc" != 0 ] && grep -q "link can:$IFACE: the controller's configuration differs from the plant's: controller.kp: plant" "$OUT/mismatch.out"; then
  ok "mismatch: host-sim refused the controller, naming controller.kp (rc $rc)"
else
  fail "mismatch: host-sim rc $rc without a controller.kp mismatch error"
fi
if [ "$crc" != 0 ] && grep -q "controller.kp: plant .*, controller 2.5" "$OUT/mismatch-ctl.out"; then
  ok "mismatch: maglev-ctl refused the plant side, naming controller.kp (rc $crc)"
else
  fail "mismatch: maglev-ctl rc $crc without a controller.kp mismatch error"
fi
[ -e "$OUT/mismatch/timeseries.csv" ] && fail "mismatch: ticks ran against a mismatched controller" || ok "mismatch: no tick ran"

# Run G: a subset of the fault matrix over real SocketCAN (`host-sim faults --links can:IFACE`):
# the faults that act on the plant side of the bus (a gap sensor dropout, a plant stall, a dead
# amplifier). The controller restart is not in it yet: over SocketCAN a restarted maglev-ctl
# agreed on the handshake but its first command never arrived (docs/fault-matrix.md). The bus faults of the matrix act on can-loopback's in-memory bus; on vcan the
# kernel carries the frames, and cansend's injections (run A) and the bus-off frame (run E) are
# the bus faults here. Each case's verdict is one check.
echo "guest-test: run G (fault matrix subset over $IFACE)"
G_CASES=gap_dropout,plant_stall,amplifier_dead
"$HS" faults "$OUT/scenario-fd.toml" --links "can:$IFACE" --cases "$G_CASES" --duration-s 1.6 \
  --out "$OUT/faults" > "$OUT/faults.out" 2>&1
rc=$?
grep -a "host-sim faults:" "$OUT/faults.out" | sed 's/^/guest-test: /'
for c in $(echo "$G_CASES" | tr ',' ' '); do
  if grep -aqE "host-sim faults: $c +can:$IFACE +pass" "$OUT/faults.out"; then
    ok "faults: $c over can:$IFACE passes"
  else
    fail "faults: $c over can:$IFACE: $(grep -a "host-sim faults: $c " "$OUT/faults.out" | tail -1)"
    sed -n "/^### $c on/,/^### /p" "$OUT/faults/faults.md" 2>/dev/null | head -12
  fi
done
[ "$rc" = 0 ] || fail "faults: host-sim faults exited $rc"
[ -s "$OUT/faults/faults.xml" ] && ok "faults: JUnit verdicts written" || fail "faults: no faults.xml"

# Run D: the same FD loop paced to the wall clock at 1 kHz, its accounting checked. Tick n ≥ 1
# is due n periods after tick 0 ended (tick 0 waits for the controller to come up; that wait
# used to be counted into every later tick: p50 80 ms, 1000 of 1000 "missed"). Under TCG one
# tick's round trip costs more than 1 ms (run A's lockstep rate), so the loop cannot hold 1 kHz
# and lateness grows tick by tick; checked: every tick done, no tick later than the run's own
# overrun (wall time − 1 s: a wrong unit or reference time breaks it), and missed ticks
# reported when the lockstep rate is under 1 kHz.
echo "guest-test: run D (CAN FD, realtime 1 kHz)"
"$HS" run "$OUT/scenario-fd.toml" --link "can:$IFACE" --mode realtime --set sim.duration_s=1.0 \
  --out "$OUT/realtime" > "$OUT/realtime.out" 2>&1
rc=$?
tail -1 "$OUT/realtime.out"
if [ -s "$OUT/realtime/summary.json" ]; then
  r="$OUT/realtime/summary.json"
  rt_ticks=$(json_num "$r" ticks); rt_wall=$(json_num "$r" wall_s); rt_max=$(json_num "$r" max_us)
  rt_p50=$(json_num "$r" p50_us); rt_missed=$(json_num "$r" missed_ticks)
  echo "VCAN-GUEST-FIGURE: fd realtime_1khz rc=$rc ticks=$rt_ticks wall_s=$rt_wall lateness_p50_us=$rt_p50 p99_us=$(json_num "$r" p99_us) max_us=$rt_max missed_ticks=$rt_missed late_commands=$(json_num "$r" late_commands) gap_min_m=$(json_num "$r" gap_min_m) lockstep_ticks_per_s=${FD_RATE:-?}"
  [ "$rc" = 0 ] && [ "$rt_ticks" = 1000 ] && ok "realtime: 1000 ticks done" || fail "realtime: rc $rc, ticks $rt_ticks"
  awk -v m="$rt_max" -v w="$rt_wall" 'BEGIN { exit !(m <= (w - 1.0) * 1e6 + 2000) }' &&
    ok "realtime: max lateness $rt_max us within the run's overrun ($rt_wall s for 1 s)" ||
    fail "realtime: max lateness $rt_max us exceeds the run's overrun ($rt_wall s for 1 s)"
  if awk -v f="${FD_RATE:-0}" 'BEGIN { exit !(f > 0 && f < 1000) }'; then
    [ "${rt_missed:-0}" -gt 0 ] && ok "realtime: $rt_missed missed ticks reported (lockstep holds only $FD_RATE ticks/s here)" ||
      fail "realtime: no missed tick reported although lockstep holds only $FD_RATE ticks/s"
  fi
else
  fail "realtime: no summary.json"
fi

same_frames() { # $1 = candump log, $2 = host-sim --can-log: exactly the same frames
  cut -d' ' -f3 "$1" | sort > "$1.frames"
  cut -d' ' -f3 "$2" | sort > "$2.frames"
  if cmp -s "$1.frames" "$2.frames"; then
    ok "host-sim --can-log = candump -L: $(wc -l < "$2.frames") frames"
  else
    fail "$2 and $1 differ ($(wc -l < "$2.frames") vs $(wc -l < "$1.frames") frames)"
  fi
}
for run in fd classic; do
  check_log_format "$OUT/candump-$run.log"
  check_log_format "$OUT/$run-host.log"
  same_frames "$OUT/candump-$run.log" "$OUT/$run-host.log"
done
grep -q " $IFACE 170##5" "$OUT/candump-fd.log" && ok "run A: FD sensor frames with BRS" || fail "run A: no FD+BRS sensor frames"
grep -q " $IFACE 0F0##5" "$OUT/candump-fd.log" && ok "run A: FD command frames with BRS" || fail "run A: no FD+BRS command frames"
grep -q " $IFACE 180#" "$OUT/candump-classic.log" && ok "run B: classic amplifier frames" || fail "run B: no classic amplifier frames"
grep -q " $IFACE 100#" "$OUT/candump-classic.log" && ok "run B: classic command frames" || fail "run B: no classic command frames"
if grep -q "##" "$OUT/candump-classic.log"; then fail "run B: FD frames on a classic run"; fi
dump_out candump-fd.log "$OUT/candump-fd.log"
dump_out candump-classic.log "$OUT/candump-classic.log"
[ -f "$OUT/injected.txt" ] && dump_out injected.txt "$OUT/injected.txt"
# Natively (a desktop with vcan) the DBC decode runs here; in the guest run.sh does it on the host.
if [ "$GUEST" = 0 ]; then
  if python3 -c 'import cantools' 2>/dev/null; then
    bash "$HERE_DIR/dbc-check.sh" "$OUT" || fail "candump logs do not decode with the DBC"
  else
    fail "python3 with cantools is needed for the DBC decode (pip install cantools)"
  fi
fi
echo "guest-test: $FAILS failure(s)"
echo "VCAN-GUEST-COUNT: $PASSES passed, $FAILS failed"
[ "$FAILS" = 0 ]
