#!/usr/bin/env bash
# The CAN protocol cross-check, in two parts.
# 1. Frames encoded by the Rust encoder (shared/examples/dump_frames.rs) are decoded by cantools
#    with hil-configs/maglev.dbc (the reference DBC, every message of both bus modes) and must
#    give the encoded physical values within one quantisation step (and valid CRCs); the same
#    frames as a candump -L log must pass the log checker. Fails when the DBC and the code drift.
# 2. Every shipped scenario (hil-configs/*.toml), run briefly over can-loopback with --can-log,
#    and the default scenario once more on classic CAN: plain `cantools decode` with the bus's
#    DBC (maglev-kK.dbc, maglev-kK-classic.dbc; K read from the run's CSV) decodes every frame
#    of the log, strictly (exact lengths, FD/classic as declared), with values matching the
#    run's timeseries.csv within one quantisation step (scripts/candump_vs_csv.py); two of the
#    runs (FD and classic) make a live parameter change (--param-at), so the PARAM_* frames are
#    decoded there too.
set -euo pipefail
cd "$(dirname "$0")/../.."
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cargo run -q --locked -p maglev-shared --example dump_frames -- --json "$tmp/frames.jsonl" --candump "$tmp/frames.log"
rc=0
python3 scripts/dbc_crosscheck.py --frames "$tmp/frames.jsonl" >"$tmp/a.txt" || rc=1
python3 scripts/dbc_crosscheck.py --candump "$tmp/frames.log" >"$tmp/b.txt" || rc=1
for f in "$tmp/a.txt" "$tmp/b.txt"; do grep -v -E '^[0-9]+ passed, [0-9]+ failed$' "$f" | tail -n 40 || true; done
read -r pa _ fa _ < <(tail -n 1 "$tmp/a.txt") || { pa=0; fa=1; }
read -r pb _ fb _ < <(tail -n 1 "$tmp/b.txt") || { pb=0; fb=1; }
[[ "$pa$fa$pb$fb" =~ ^[0-9]+$ ]] || { pa=0; fa=1; pb=0; fb=0; rc=1; }
pass=$((pa + pb)); fail=$((fa + fb))

# Part 2: the shipped scenarios' buses.
cargo build -q --workspace --locked --profile test --bins
B=target/debug/host-sim
runs=()
for scen in hil-configs/*.toml; do runs+=("$scen|fd|"); done
runs+=("hil-configs/ems-mg.toml|classic|can.fd=false")
# A live parameter change (PARAM_ITEM / PARAM_COMMIT / PARAM_ACK on the bus) on both buses.
live=(--param-at 100:controller.gap.bandwidth_hz=1.5)
runs+=("hil-configs/ems-mg.toml|fd-live|" "hil-configs/ems-mg.toml|classic-live|can.fd=false")
for spec in "${runs[@]}"; do
  IFS='|' read -r scen bus set <<<"$spec"
  name=$(basename "$scen" .toml)-$bus
  sets=(--set sim.duration_s=0.3)
  [ -n "$set" ] && sets+=(--set "$set")
  case "$bus" in *-live) sets+=("${live[@]}") ;; esac
  if ! $B run "$scen" --link can-loopback --can-log "$tmp/$name.log" --out "$tmp/$name" --quiet "${sets[@]}" >"$tmp/$name.run" 2>&1; then
    cat "$tmp/$name.run"; echo "FAIL: $name: host-sim run failed"; fail=$((fail + 1)); rc=1; continue
  fi
  k=$(head -n 1 "$tmp/$name/timeseries.csv" | tr ',' '\n' | grep -c -E '^gap[0-9]+_m$')
  dbc=hil-configs/maglev-k$k.dbc
  case "$bus" in classic*) dbc=hil-configs/maglev-k$k-classic.dbc ;; esac
  case "$bus" in *-live) n=$(grep -cE " 70[456]#" "$tmp/$name.log" || true)
    if [ "${n:-0}" -ge 3 ]; then echo "--- $name: $n live-parameter frames on the bus"; pass=$((pass + 1))
    else echo "FAIL: $name: no live-parameter frames in the log"; fail=$((fail + 1)); rc=1; fi ;; esac
  echo "--- $scen ($bus, K = $k) with $dbc"
  python3 scripts/candump_vs_csv.py --dbc "$dbc" --log "$tmp/$name.log" --csv "$tmp/$name/timeseries.csv" >"$tmp/$name.txt" || rc=1
  grep -v -E '^[0-9]+ passed, [0-9]+ failed$' "$tmp/$name.txt" | tail -n 30 || true
  read -r p _ f _ < <(tail -n 1 "$tmp/$name.txt") || { p=0; f=1; }
  [[ "$p$f" =~ ^[0-9]+$ ]] || { p=0; f=1; rc=1; }
  pass=$((pass + p)); fail=$((fail + f))
done
echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ] || rc=1
exit $rc
