#!/usr/bin/env bash
# The main job on the default scenario: set-up, build, one closed-loop EMS-MG run (hil-configs/ems-mg.toml).
# Extra arguments go to `host-sim run` (e.g. --link iceoryx2, --set speed_kmh=450).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cargo build --release --locked -p maglev-host-sim
exec target/release/host-sim run hil-configs/ems-mg.toml --link inproc --out out/ems-mg "$@"
