#!/usr/bin/env bash
# The closed loop over real SocketCAN (vcan, CAN FD and classic) with can-utils peers, inside a
# QEMU guest, because this machine's kernel has no AF_CAN. Fails when the guest's result is
# missing or a failure (scripts/vcan-guest/run.sh checks both the QEMU exit status and the
# result line). On a desktop with vcan, scripts/vcan-guest/README.md runs the same test natively.
set -euo pipefail
cd "$(dirname "$0")/../.."
bash scripts/vcan-guest/run.sh
