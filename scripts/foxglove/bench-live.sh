#!/usr/bin/env bash
# Benchmark of the live stream (figures, not a test; nothing here passes or fails on speed):
# 1. lockstep inproc throughput (simulated s per wall s, summary.json realtime_factor) of a
#    default run without --live and with --live but no client, REPS alternating pairs;
# 2. a lockstep run at --live-decimation 1 watched by the real client (messages/s delivered,
#    ticks dropped by the publisher);
# 3. the same with a deliberately slow client (--slow-ms 2 per message).
# Usage: scripts/foxglove/bench-live.sh [HOST_SIM] [DURATION_S] [REPS]
set -euo pipefail
cd "$(dirname "$0")/../.."
B=${1:-target/debug/host-sim}
DUR=${2:-10}
REPS=${3:-3}
tmp=$(mktemp -d)
pid=""
cleanup() { [ -n "$pid" ] && kill "$pid" 2>/dev/null; wait 2>/dev/null; rm -rf "$tmp"; }
trap cleanup EXIT
rf() { python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['realtime_factor'])" "$1/summary.json"; }
for i in $(seq 1 "$REPS"); do
  $B run hil-configs/ems-mg.toml --set sim.duration_s="$DUR" --quiet --out "$tmp/off$i" >/dev/null 2>&1
  $B run hil-configs/ems-mg.toml --set sim.duration_s="$DUR" --quiet --live 127.0.0.1:0 --out "$tmp/on$i" >/dev/null 2>&1
  echo "rep $i: realtime factor without --live $(rf "$tmp/off$i"), with --live and no client $(rf "$tmp/on$i")"
done
python3 - "$tmp" "$REPS" <<'PY'
import json, statistics, sys
d, n = sys.argv[1], int(sys.argv[2])
off = [json.load(open(f"{d}/off{i}/summary.json"))["realtime_factor"] for i in range(1, n + 1)]
on = [json.load(open(f"{d}/on{i}/summary.json"))["realtime_factor"] for i in range(1, n + 1)]
mo, mn = statistics.median(off), statistics.median(on)
print(f"median realtime factor: without --live {mo:.1f}, with --live (no client) {mn:.1f}: {100 * (mn / mo - 1):+.1f} %")
PY
watch() {  # NAME EXTRA_CLIENT_ARGS...
  local name=$1; shift
  $B run hil-configs/ems-mg.toml --set sim.duration_s="$DUR" --quiet --live 127.0.0.1:0 --live-decimation 1 \
    --live-wait-client-s 60 --out "$tmp/$name" >"$tmp/$name.log" 2>&1 &
  pid=$!
  local url=""
  for _ in $(seq 1 600); do
    url=$(grep -o -m1 'ws://[0-9.]*:[0-9]*' "$tmp/$name.log" 2>/dev/null || true); [ -n "$url" ] && break; sleep 0.1
  done
  node scripts/foxglove/live-client.mjs "$url" "$tmp/$name.json" --topic /sensor --timeout-s 300 "$@" >/dev/null || true
  wait "$pid" || true; pid=""
  python3 - "$tmp/$name" "$tmp/$name.json" "$name" <<'PY'
import json, sys
s = json.load(open(sys.argv[1] + "/summary.json")); c = json.load(open(sys.argv[2])); lv = s["live"]
n = len(c["messages"]); span = max((c.get("last_ms", 0) - c.get("first_ms", 0)) / 1000, 1e-9)
print(f"{sys.argv[3]}: run wall {s['wall_s']:.2f} s (realtime factor {s['realtime_factor']:.1f}), "
      f"{n} /sensor messages delivered over {span:.2f} s = {n / span:.0f} msg/s; "
      f"publisher: {lv['ticks_published']} ticks published, {lv['ticks_dropped']} dropped, "
      f"{lv['time_broadcasts']} time broadcasts")
PY
}
watch client
watch slow-client --slow-ms 2
