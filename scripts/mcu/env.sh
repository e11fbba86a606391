# Sourced by scripts/mcu/*.sh: the toolchain of ../../shared/recipes/cortex-m.md.
# Debian's rustc-web/cargo-web 1.96 with its library source builds `core` for the thumb target;
# rustup's toolchains (first in PATH) cannot, so both are named explicitly.
MCU_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
MCU_DIR="$MCU_ROOT/firmware/mcu"
MCU_TARGET=thumbv7em-none-eabihf
MCU_ELF_DIR="$MCU_DIR/target/$MCU_TARGET/release"
mcu_cargo() {
  RUSTC=/usr/bin/rustc RUSTC_BOOTSTRAP=1 /usr/bin/cargo "$@"
}
mcu_need() {
  local missing=()
  for t in /usr/bin/rustc /usr/bin/cargo ld.lld-22 qemu-system-arm; do
    command -v "$t" >/dev/null 2>&1 || missing+=("$t")
  done
  [ -d /usr/lib/rustlib/src/rust/library/core ] || missing+=("rust-web-src (/usr/lib/rustlib/src/rust)")
  if [ ${#missing[@]} -gt 0 ]; then
    echo "mcu: missing ${missing[*]}; run scripts/setup.sh" >&2
    return 1
  fi
}
