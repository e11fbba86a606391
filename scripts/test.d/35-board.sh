#!/usr/bin/env bash
# The STM32G474 board image (firmware/boards/stm32g474), checked without hardware:
# 1. the board's pure glue on the host (filters, frame-format mapping, amplifier gate, cycle
#    statistics + status frame): cargo test --test glue;
# 2. the image builds and links for thumbv7em-none-eabihf with Debian's toolchain (LTO);
#    flash/RAM figures (arm-none-eabi-size) within the G474's 512 KiB / 128 KiB;
# 3. symbol sizes: the TIM2 and FDCAN1_IT0 handlers, Controller::step and the CAN node are really in the image
#    (an image the optimiser reduced to a panic loop links too, but fails here);
# 4. the link-time panic-freedom proof of the tick path (FDCAN1_IT0 / TIM2 → CanNode → FDCAN1), the
#    `tick-proof` binary, and its negative control (a planted panic must fail the link).
# Ends with `N passed, M failed`.
set -uo pipefail
cd "$(dirname "$0")/../.."
source scripts/mcu/env.sh
mcu_need || exit 1
dir=firmware/boards/stm32g474
elf_dir="$dir/target/thumbv7em-none-eabihf/release"
sym=maglev_board_panic_reachable_from_the_control_tick
pass=0; fail=0
ok() { echo "35-board: ok: $*"; pass=$((pass + 1)); }
bad() { echo "35-board: FAILED: $*" >&2; fail=$((fail + 1)); }
board_cargo() { (cd "$dir" && mcu_cargo "$@" --release --target thumbv7em-none-eabihf -Zbuild-std=core --locked); }
log="$(mktemp)"; trap 'rm -f "$log"' EXIT
t0=$(date +%s)

# 1. host tests (rustup's toolchain, its own target dir)
if (cd "$dir" && CARGO_TARGET_DIR=target/host cargo test --locked --test glue) >"$log" 2>&1; then
  ok "host tests of the board glue: $(grep -E '^test result' "$log" | head -1)"
else
  cat "$log"; bad "host tests of the board glue"
fi
t1=$(date +%s)

# 2. the image
if board_cargo build --bin maglev-board-stm32g474 >"$log" 2>&1; then
  ok "image builds and links ($elf_dir/maglev-board-stm32g474)"
  elf="$elf_dir/maglev-board-stm32g474"
  read -r text data bss _ < <(arm-none-eabi-size "$elf" | awk 'NR == 2 { print $1, $2, $3 }')
  flash=$((text + data)); ram=$((data + bss))
  echo "35-board: image: flash $flash B (text $text + data $data) of 524288, static RAM $ram B (data $data + bss $bss) of 131072"
  if [ "$flash" -le 524288 ] && [ "$ram" -le 131072 ]; then ok "fits 512 KiB flash / 128 KiB RAM"; else bad "does not fit the G474"; fi
  # 3. symbol sizes
  nm_out="$(arm-none-eabi-nm -S -C "$elf")"
  # total size of the symbols whose demangled name matches $1 (nm -S: address size type name)
  size_of() {
    local s=0 sz
    while read -r sz; do s=$((s + 16#$sz)); done < <(grep -E "$1" <<<"$nm_out" | awk '{ print $2 }')
    echo "$s"
  }
  tim2=$(size_of ' T TIM2$'); rx=$(size_of ' T FDCAN1_IT0$')
  step=$(size_of 'Controller>::step$'); node=$(size_of 'CanNode<')
  echo "35-board: symbols: TIM2 $tim2 B, FDCAN1_IT0 $rx B, Controller::step $step B, CanNode<Fdcan1> functions $node B, text $text B"
  if [ "$tim2" -ge 256 ] && [ "$rx" -ge 1024 ] && [ "$step" -ge 1024 ] && [ "$node" -ge 1024 ] && [ "$text" -ge 16384 ]; then
    ok "the control path is in the image (not a panic loop)"
  else
    bad "TIM2 / FDCAN1_IT0 / Controller::step / CanNode missing or tiny: the image is not the controller"
  fi
else
  cat "$log"; bad "image build"
fi
t2=$(date +%s)

# 4. panic-freedom proof of the tick path, and its negative control
if board_cargo build --bin tick-proof >"$log" 2>&1; then
  if arm-none-eabi-nm "$elf_dir/tick-proof" | grep -qiE 'panic|rust_begin_unwind'; then
    bad "panic symbols present in tick-proof"
  else
    ok "tick-proof links: no panic path reachable from FDCAN1_IT0 / TIM2 → CanNode → FDCAN1 ($(arm-none-eabi-size "$elf_dir/tick-proof" | awk 'NR == 2 { printf "text %d B", $1 }'))"
  fi
else
  cat "$log"
  if grep -q "$sym" "$log"; then
    bad "a panic path is reachable from the board's control tick; callers of core's panic machinery:"
    if board_cargo build --bin tick-proof --features diagnose-panics >/dev/null 2>&1; then
      arm-none-eabi-objdump -d -C -l "$elf_dir/tick-proof" | awk '
        /^[0-9a-f]+ <.*>:$/ { fn = $0; sub(/^[0-9a-f]+ </, "", fn); sub(/>:$/, "", fn) }
        /^\/.*:[0-9]+/ { loc = $1 }
        /\tbl?\.?w?\t/ && /panic|unwrap_failed|expect_failed|_fail>/ {
          if (fn !~ /panicking|rust_begin_unwind/) print "35-board:   " loc "  (in " substr(fn, 1, 70) ")"
        }' | sort -u >&2
    fi
  else
    bad "tick-proof did not build"
  fi
fi
if board_cargo build --bin tick-proof --features planted-panic >"$log" 2>&1; then
  bad "negative control: the planted panic linked; the proof would not catch a panic"
elif grep -q "undefined symbol: $sym" "$log"; then
  ok "negative control: the planted panic in the control tick is rejected at link time"
else
  cat "$log"; bad "negative control failed for another reason than the planted panic"
fi
t3=$(date +%s)
echo "35-board: host tests $((t1 - t0)) s, image $((t2 - t1)) s, proof $((t3 - t2)) s"
echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
