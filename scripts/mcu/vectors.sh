#!/usr/bin/env bash
# Regenerate the MCU test vectors from the current host controller and plant
# (tests/src/bin/mcu_vectors.rs) into DIR (default target/mcu-vectors).
# usage: scripts/mcu/vectors.sh [DIR]
set -euo pipefail
cd "$(dirname "$0")/../.."
out="${1:-target/mcu-vectors}"
if ! log="$(cargo run -q ${MCU_CARGO_LOCKED---locked} --profile test -p maglev-tests --bin mcu_vectors -- --out "$out" 2>&1)"; then
  echo "$log"; echo "mcu vectors: mcu_vectors failed" >&2; exit 1
fi
grep '^mcu_vectors' <<<"$log" || true
