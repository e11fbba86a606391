#!/usr/bin/env bash
# Run the image on QEMU's mps2-an386 (Cortex-M4F) with semihosting and -icount.
# usage: scripts/mcu/run.sh [SHIFT] [ELF]   (SHIFT = -icount shift, default 0)
# Exit status: the image's semihosting exit status (0 = every case matched the host), 124 on
# timeout; fails (2) if the image printed no MCU_RESULT marker. The output goes to stdout.
set -euo pipefail
source "$(dirname "$0")/env.sh"
shift_n="${1:-0}"
elf="${2:-$MCU_ELF_DIR/maglev-mcu}"
[ -f "$elf" ] || { echo "mcu run: no image at $elf (run scripts/mcu/build.sh)" >&2; exit 2; }
out="$(mktemp)"
trap 'rm -f "$out"' EXIT
set +e
timeout 60 qemu-system-arm -machine mps2-an386 -cpu cortex-m4 -nographic -monitor none \
  -semihosting-config enable=on,target=native -icount shift="$shift_n",sleep=off -kernel "$elf" >"$out" 2>&1
rc=$?
set -e
cat "$out"
if [ $rc -eq 124 ]; then echo "mcu run: QEMU timed out after 60 s (HardFault loop?)" >&2; exit 124; fi
if ! grep -q '^MCU_RESULT ' "$out"; then echo "mcu run: no MCU_RESULT marker (exit $rc)" >&2; exit 2; fi
if grep -q '^MCU_RESULT PASS' "$out" && [ $rc -ne 0 ]; then echo "mcu run: PASS marker but exit $rc" >&2; exit 2; fi
exit $rc
