#!/usr/bin/env bash
# Build the Cortex-M4F image (release, LTO) of firmware/mcu for thumbv7em-none-eabihf.
# usage: scripts/mcu/build.sh [VECTOR_DIR]   (default tests/vectors; see tests/vectors/README.md)
# Prints the ELF's path and its size (arm-none-eabi-size) on success.
set -euo pipefail
source "$(dirname "$0")/env.sh"
mcu_need
if [ $# -ge 1 ]; then export MAGLEV_MCU_VECTORS="$(cd "$1" && pwd)"; fi
cd "$MCU_DIR"
mcu_cargo build --release --target "$MCU_TARGET" -Zbuild-std=core --bin maglev-mcu
if command -v arm-none-eabi-size >/dev/null; then
  arm-none-eabi-size -A "$MCU_ELF_DIR/maglev-mcu" | awk '$1 ~ /^\.(vector_table|text|rodata|data|bss|uninit)$/'
  arm-none-eabi-size "$MCU_ELF_DIR/maglev-mcu"
fi
echo "mcu image: $MCU_ELF_DIR/maglev-mcu"
