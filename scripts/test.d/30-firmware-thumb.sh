#!/usr/bin/env bash
# The firmware on its target instruction set (../shared/recipes/cortex-m.md):
# 1. the maglev-firmware library for thumbv7em-none-eabihf (Debian's rustc 1.96, -Zbuild-std=core);
# 2. the Cortex-M4F image firmware/mcu (cortex-m-rt, memory.x), with test vectors generated
#    from the current controller and plant (scripts/mcu/vectors.sh; the image and the proof
#    include the case's ControllerParams, so a stale snapshot could not even compile);
# 3. the link-time panic-freedom proof of the control tick, with its negative control.
set -euo pipefail
cd "$(dirname "$0")/../.."
source scripts/mcu/env.sh
mcu_need
t0=$(date +%s)
echo "30-firmware-thumb: maglev-firmware for thumbv7em-none-eabihf"
if ! log="$(mcu_cargo build -p maglev-firmware --release --locked --target thumbv7em-none-eabihf \
  -Zbuild-std=core --target-dir target/thumb 2>&1)"; then
  echo "$log"; echo "30-firmware-thumb: maglev-firmware did not build for thumbv7em-none-eabihf" >&2; exit 1
fi
grep -vE '^\s+(Compiling|Blocking)' <<<"$log" || true
t1=$(date +%s)
echo "30-firmware-thumb: MCU image"
bash scripts/mcu/vectors.sh target/mcu-vectors
if ! log="$(bash scripts/mcu/build.sh target/mcu-vectors 2>&1)"; then
  echo "$log"; echo "30-firmware-thumb: the MCU image did not build" >&2; exit 1
fi
grep -vE '^\s+(Compiling|Blocking)' <<<"$log" || true
t2=$(date +%s)
echo "30-firmware-thumb: panic-freedom proof"
bash scripts/mcu/proof.sh target/mcu-vectors
t3=$(date +%s)
echo "30-firmware-thumb: library $((t1 - t0)) s, image $((t2 - t1)) s, proof $((t3 - t2)) s"
