#!/usr/bin/env bash
# Panic-freedom of the control tick, proved at link time (firmware/mcu/README.md).
# 1. Builds the `tick-proof` binary (release profile, LTO, like the image): its #[panic_handler]
#    calls a symbol that is defined nowhere, so the link fails if any panic path is reachable
#    from ControlNode::tick (→ Controller::step) or ControlNode::new (→ Controller::new).
# 2. Negative control: the same build with the `planted-panic` feature (one bounds-checked index
#    on a runtime value in the tick) MUST fail to link with that symbol, showing the check bites.
# usage: scripts/mcu/proof.sh [VECTOR_DIR]
set -euo pipefail
source "$(dirname "$0")/env.sh"
mcu_need
if [ $# -ge 1 ]; then export MAGLEV_MCU_VECTORS="$(cd "$1" && pwd)"; fi
cd "$MCU_DIR"
sym=maglev_mcu_panic_reachable_from_the_control_tick
log="$(mktemp)"; trap 'rm -f "$log"' EXIT
if ! mcu_cargo build --release --target "$MCU_TARGET" -Zbuild-std=core --bin tick-proof >"$log" 2>&1; then
  cat "$log"
  if grep -q "$sym" "$log"; then
    echo "proof: FAILED: a panic path is reachable from the control tick. Functions calling into" >&2
    echo "proof: core's panic machinery (build with feature diagnose-panics, disassembled):" >&2
    if mcu_cargo build --release --target "$MCU_TARGET" -Zbuild-std=core --bin tick-proof \
         --features diagnose-panics >/dev/null 2>&1; then
      arm-none-eabi-objdump -d -C -l "$MCU_ELF_DIR/tick-proof" | awk '
        /^[0-9a-f]+ <.*>:$/ { fn = $0; sub(/^[0-9a-f]+ </, "", fn); sub(/>:$/, "", fn) }
        /^\/.*:[0-9]+/ { loc = $1 }
        /\tbl?\.?w?\t/ && /panic|unwrap_failed|expect_failed|_fail>/ {
          if (fn !~ /panicking|rust_begin_unwind/) print "proof:   " loc "  (in " substr(fn, 1, 70) ")"
        }' | sort -u >&2
    fi
  else
    echo "proof: FAILED: tick-proof did not build" >&2
  fi
  exit 1
fi
if nm_out="$(arm-none-eabi-nm "$MCU_ELF_DIR/tick-proof" 2>/dev/null)"; then
  if grep -qiE 'panic|rust_begin_unwind' <<<"$nm_out"; then
    echo "proof: FAILED: panic symbols present in tick-proof:" >&2; grep -iE 'panic|rust_begin_unwind' <<<"$nm_out" >&2; exit 1
  fi
fi
echo "proof: tick-proof links: no panic path reachable from control_tick (CanNode::poll/deadline → SensorAssembler, Controller::step, encode_command_sample, the CAN endpoint)"
# The production-shaped image also boots and ticks: 10 SysTick periods, then semihosting exit 0.
if ! timeout 20 qemu-system-arm -machine mps2-an386 -cpu cortex-m4 -nographic -monitor none \
     -semihosting-config enable=on,target=native -icount shift=0,sleep=off \
     -kernel "$MCU_ELF_DIR/tick-proof" >/dev/null 2>&1; then
  echo "proof: FAILED: tick-proof did not run 10 control ticks under QEMU" >&2; exit 1
fi
if command -v arm-none-eabi-size >/dev/null; then
  echo "proof: tick-proof (the production tick path alone): $(arm-none-eabi-size "$MCU_ELF_DIR/tick-proof" | awk 'NR == 2 { printf "flash %d B (text %d + data %d), static RAM %d B (data + bss)", $1 + $2, $1, $2, $2 + $3 }')"
fi
if mcu_cargo build --release --target "$MCU_TARGET" -Zbuild-std=core --bin tick-proof --features planted-panic >"$log" 2>&1; then
  echo "proof: FAILED: the negative control (planted-panic) linked; the check would not catch a panic" >&2
  exit 1
fi
if ! grep -q "undefined symbol: $sym" "$log"; then
  cat "$log"; echo "proof: FAILED: the negative control failed for another reason than the planted panic" >&2; exit 1
fi
echo "proof: negative control: the planted panic is rejected at link time (undefined symbol: $sym)"
