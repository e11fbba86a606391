#!/usr/bin/env bash
# The live Foxglove stream with a real client: `host-sim run --live` (realtime, so the run plays
# at 1 kHz; it waits for the client to subscribe) over inproc, iceoryx2 and can-loopback, watched by npm
# @foxglove/ws-protocol's FoxgloveClient on `ws` (scripts/foxglove/live-client.mjs, installed by
# scripts/setup.sh from the committed package-lock.json). scripts/foxglove/check-live.py then
# checks >= 1000 decoded /sensor messages against timeseries.csv at the same ticks, the live
# channels and schemas against samples.mcap's, the time messages and the summary's counters.
# Every run also has --live-params: after 1000 messages the client sets a bad gain (refused,
# unchanged) and a lower voltage limit, which must bind in the recorded commands from the tick
# /parameter_changes announces — the tick of the set on inproc and iceoryx2 (the new
# configuration travels with that tick's sample to maglev-ctl), a few ticks later on
# can-loopback (the CAN transfer: items, then a commit naming the tick it applies at).
set -euo pipefail
cd "$(dirname "$0")/../.."
cargo build -q --locked --profile test -p maglev-host-sim --bins
[ -d scripts/foxglove/node_modules/@foxglove/ws-protocol ] || (cd scripts/foxglove && npm ci --no-audit --no-fund --silent)
B=target/debug/host-sim
tmp=$(mktemp -d)
pid=""
cleanup() { [ -n "$pid" ] && kill "$pid" 2>/dev/null; wait 2>/dev/null; rm -rf "$tmp"; }
trap cleanup EXIT
pass=0; fail=0
LIMIT=75
for link in inproc iceoryx2 can-loopback; do
  d="$tmp/$link"
  extra=(--live-params)
  tune=(--set "magnets.voltage_max_v=$LIMIT" --bad controller.kp=-1 --after 1000)
  $B run hil-configs/ems-mg.toml --link "$link" --mode realtime --set sim.duration_s=3 --quiet \
    --live 127.0.0.1:0 --live-decimation 1 --live-wait-client-s 60 "${extra[@]}" --out "$d" >"$d.log" 2>&1 &
  pid=$!
  url=""
  for _ in $(seq 1 600); do
    url=$(grep -o -m1 'ws://[0-9.]*:[0-9]*' "$d.log" 2>/dev/null || true)
    [ -n "$url" ] && break
    kill -0 "$pid" 2>/dev/null || break
    sleep 0.1
  done
  if [ -z "$url" ]; then
    cat "$d.log"; echo "FAIL: $link: no live address announced"; fail=$((fail + 1)); pid=""; continue
  fi
  node scripts/foxglove/live-client.mjs "$url" "$d.json" --topic /sensor --min 1000 --timeout-s 120 "${tune[@]}" || true
  rc=0; wait "$pid" || rc=$?; pid=""
  if [ "$rc" -ne 0 ]; then cat "$d.log"; echo "FAIL: $link: host-sim run exited $rc"; fail=$((fail + 1)); continue; fi
  python3 scripts/foxglove/check-live.py "$d.json" "$d" --min 1000 "${tune[@]}" >"$d.check" || true
  echo "$link:"; grep -v -E '^[0-9]+ passed, [0-9]+ failed$' "$d.check" || true
  read -r p _ f _ < <(tail -n 1 "$d.check") || { p=0; f=1; }
  [[ "$p$f" =~ ^[0-9]+$ ]] || { p=0; f=1; }
  pass=$((pass + p)); fail=$((fail + f))
done
echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
