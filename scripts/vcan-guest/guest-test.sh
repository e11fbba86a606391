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
#   * run B, classic CAN: the same with `--external-controller`, maglev-ctl started by this script;
#   * checks: both runs exit 0, no contact / gap event, the controller counted >= 1 stale and
#     >= 1 corrupt frame in run A and kept levitating (gap_min_m > 0), and every candump line has
#     the -L format. Prints `VCAN-GUEST-FIGURE:` lines (ticks/s over vcan) and, in the guest, the
#     candump log as gzip+base64 between markers for run.sh to decode with the DBC on the host.
# Smoke mode (--mode smoke): only candump/cansend round trips of a classic and an FD+BRS frame.
# Exit status 0 = pass.
set -u
IFACE=vcan0 BIN=. SCEN=scenario.toml OUT=/tmp/vcan-test MODE=full GUEST=0
while [ $# -gt 0 ]; do
  case "$1" in
    --iface) IFACE=$2; shift ;;
    --bin) BIN=$2; shift ;;
    --scenario) SCEN=$2; shift ;;
    --out) OUT=$2; shift ;;
    --mode) MODE=$2; shift ;;
    --guest) GUEST=1 ;;
    *) echo "guest-test: unknown argument $1"; exit 2 ;;
  esac
  shift
done
FAILS=0
fail() { echo "guest-test: FAIL: $*"; FAILS=$((FAILS + 1)); }
ok() { echo "guest-test: ok: $*"; }
now_ms() { awk '{printf "%d", $1 * 1000}' /proc/uptime; }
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

echo "guest-test: full mode not wired yet"
exit 1
