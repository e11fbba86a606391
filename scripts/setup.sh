#!/usr/bin/env bash
# Installs everything the project needs on a fresh Debian 12 machine (idempotent, quiet).
# - Debian packages: QEMU (x86 guest for vcan, arm for the MCU image), Debian's rustc-web/cargo-web
#   with library source (to build `core` for thumbv7em-none-eabihf), lld, busybox, can-utils.
# - Debian: chromium (renders report.html headless in the report tests).
# - npm (Node 20, from the registry): @foxglove/ws-protocol + ws into scripts/foxglove/ from its
#   committed package-lock.json (the real Foxglove client of the live-stream stage 27).
# - PyPI: cantools (the independent DBC decoder used in the protocol cross-check), mcap (the
#   third-party reader samples.mcap is checked with).
set -euo pipefail
need_apt=()
for pkg in rustc-web cargo-web rust-web-src lld-22 qemu-system-arm qemu-system-x86 busybox-static can-utils binutils-arm-none-eabi slurmctld slurmd slurm-client munge chromium; do
  dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || need_apt+=("$pkg")
done
if [ ${#need_apt[@]} -gt 0 ]; then
  echo "setup: installing Debian packages: ${need_apt[*]}"
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO=sudo
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${need_apt[@]}" >/dev/null
fi
if ! python3 -c "import cantools" 2>/dev/null; then
  echo "setup: installing cantools (PyPI)"
  python3 -m pip install -q cantools
fi
if ! python3 -c "import mcap.reader" 2>/dev/null; then
  echo "setup: installing mcap (PyPI)"
  python3 -m pip install -q mcap
fi
if ! command -v npm >/dev/null; then
  echo "setup: installing nodejs and npm (Debian)"
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO=sudo
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends nodejs npm >/dev/null
fi
if ! [ -d "$(dirname "$0")/foxglove/node_modules/@foxglove/ws-protocol" ]; then
  echo "setup: installing @foxglove/ws-protocol and ws (npm ci, scripts/foxglove)"
  (cd "$(dirname "$0")/foxglove" && npm ci --no-audit --no-fund --silent)
fi
