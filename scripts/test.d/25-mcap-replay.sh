#!/usr/bin/env bash
# samples.mcap against a third-party reader, and the open-loop replay, through the CLI:
# 1. a short default run (inproc, lockstep); its samples.mcap opened with the PyPI `mcap` reader
#    (scripts/check-mcap.py): every channel has a schema, message counts match the ticks, values
#    match timeseries.csv, the raw channels are the bits of the JSON ones;
# 2. `host-sim replay RUN/samples.mcap` must reproduce every command bit for bit (exit 0);
# 3. negative control: replay with a changed controller gain must fail (exit 1) naming the
#    first differing tick and field.
set -euo pipefail
cd "$(dirname "$0")/../.."
cargo build -q --workspace --locked --profile test --bins
B=target/debug/host-sim
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
pass=0; fail=0
check() { if eval "$2"; then pass=$((pass + 1)); else fail=$((fail + 1)); echo "FAIL: $1"; fi; }
$B run hil-configs/ems-mg.toml --set sim.duration_s=2 --out "$tmp/run" --quiet >"$tmp/run.log" 2>&1 || { cat "$tmp/run.log"; echo "0 passed, 1 failed"; exit 1; }
python3 scripts/check-mcap.py "$tmp/run" >"$tmp/mcap.txt" || true
grep -v -E '^[0-9]+ passed, [0-9]+ failed$' "$tmp/mcap.txt" | tail -n 30 || true
read -r p _ f _ < <(tail -n 1 "$tmp/mcap.txt") || { p=0; f=1; }
[[ "$p$f" =~ ^[0-9]+$ ]] || { p=0; f=1; }
pass=$((pass + p)); fail=$((fail + f))
check "replay of the recorded run is bit-identical" "$B replay $tmp/run/samples.mcap >$tmp/replay.txt 2>&1"
cat "$tmp/replay.txt"
rc=0; $B replay "$tmp/run/samples.mcap" --set controller.gap.flux_tau_s=0.02 >"$tmp/neg.txt" 2>&1 || rc=$?
cat "$tmp/neg.txt"
check "replay with a changed gain exits 1" "[ $rc -eq 1 ]"
check "the failure names the first differing tick and field" "grep -q -E 'tick [0-9]+: [a-z_]+(\[[0-9]\])? differs' $tmp/neg.txt"
echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
