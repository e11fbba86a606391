#!/usr/bin/env bash
# The CAN protocol cross-check: frames encoded by the Rust encoder (shared/examples/dump_frames.rs)
# are decoded by cantools with hil-configs/maglev.dbc and must give the encoded physical values
# within one quantisation step (and valid CRCs); the same frames as a candump -L log must pass the
# log checker. Fails when the DBC and the code drift apart.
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
echo "$((pa + pb)) passed, $((fa + fb)) failed"
exit $rc
