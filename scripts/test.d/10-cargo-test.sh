#!/usr/bin/env bash
# Host unit, physics and closed-loop tests of the whole workspace.
set -euo pipefail
cargo test --workspace --locked --no-fail-fast 2>&1
