#!/usr/bin/env bash
# Decode the candump -L logs of a vcan test run (guest-test.sh's OUT dir) with the project's
# DBC through an independent decoder, cantools (scripts/dbc_crosscheck.py --candump):
#   * the clean classic run decodes without a single failure;
#   * the CAN FD run too, once the two frames cansend injected are taken out;
#   * the injected stale frame alone decodes (valid CRC, only its counter is old);
#   * the injected corrupt frame alone fails.
#   bash scripts/vcan-guest/dbc-check.sh OUTDIR
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/../.." && pwd)"
OUT="$1"
say() { echo "dbc-check: $*"; }
die() { echo "dbc-check: FAIL: $*" >&2; exit 1; }
for f in candump-fd.log candump-classic.log injected.txt; do
  [ -s "$OUT/$f" ] || die "$OUT/$f is missing"
done
XC="$ROOT/scripts/dbc_crosscheck.py"
[ -f "$XC" ] || die "$XC missing"
xcheck() { python3 "$XC" --candump "$1" > "$1.dbc.txt" 2>&1; }
xcheck "$OUT/candump-classic.log" || { cat "$OUT/candump-classic.log.dbc.txt"; die "classic run"; }
say "classic run: $(tail -1 "$OUT/candump-classic.log.dbc.txt")"
stale="$(awk '$1 == "stale" {print $2}' "$OUT/injected.txt")"
corrupt="$(awk '$1 == "corrupt" {print $2}' "$OUT/injected.txt")"
[ -n "$stale" ] && [ -n "$corrupt" ] || die "injected.txt incomplete"
grep -v -F -e " $stale" -e " $corrupt" "$OUT/candump-fd.log" > "$OUT/candump-fd-clean.log"
[ $(( $(wc -l < "$OUT/candump-fd.log") - $(wc -l < "$OUT/candump-fd-clean.log") )) -ge 2 ] ||
  die "the injected frames are not in the FD candump log"
xcheck "$OUT/candump-fd-clean.log" || { cat "$OUT/candump-fd-clean.log.dbc.txt"; die "FD run"; }
say "FD run without the 2 injected frames: $(tail -1 "$OUT/candump-fd-clean.log.dbc.txt")"
grep -F " $stale" "$OUT/candump-fd.log" | head -1 > "$OUT/stale-only.log"
xcheck "$OUT/stale-only.log" || { cat "$OUT/stale-only.log.dbc.txt"; die "the injected stale frame should decode (valid CRC)"; }
say "injected stale frame decodes (valid CRC, old counter): $(tail -1 "$OUT/stale-only.log.dbc.txt")"
grep -F " $corrupt" "$OUT/candump-fd.log" | head -1 > "$OUT/corrupt-only.log"
if xcheck "$OUT/corrupt-only.log"; then die "cantools accepted the injected corrupt frame $corrupt"; fi
say "injected corrupt frame is rejected: $(grep -m1 FAIL "$OUT/corrupt-only.log.dbc.txt")"
