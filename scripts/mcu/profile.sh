#!/usr/bin/env bash
# Where the control tick's instructions go (what dominates the budget): runs the image under
# QEMU with one instruction per translation block and the exec trace streamed into
# scripts/mcu/profile.py (nothing large is written to disk). Takes ~1 min.
# usage: scripts/mcu/profile.sh [CASE [ELF]]   (CASE: 0..5 = FD K=2,4,8, classic K=2,4,8; default 1)
set -euo pipefail
source "$(dirname "$0")/env.sh"
case_n="${1:-1}"
elf="${2:-$MCU_ELF_DIR/maglev-mcu}"
[ -f "$elf" ] || { echo "profile: no image at $elf (run scripts/mcu/build.sh)" >&2; exit 2; }
dir="$(mktemp -d)"; trap 'rm -rf "$dir"' EXIT
mkfifo "$dir/trace"
python3 "$(dirname "$0")/profile.py" "$elf" "$case_n" <"$dir/trace" &
py=$!
timeout 300 qemu-system-arm -machine mps2-an386 -cpu cortex-m4 -nographic -monitor none \
  -semihosting-config enable=on,target=native -icount shift=0,sleep=off -singlestep \
  -d exec,nochain -D "$dir/trace" -kernel "$elf" >/dev/null 2>&1 || true
wait $py
