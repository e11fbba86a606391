#!/usr/bin/env bash
# Fuzzing (issue 12 item 7): every cargo-fuzz target of fuzz/ (CAN decoders and both assemblers,
# Controller::step, the iceoryx2 payloads, the scenario parser + validation) for a short fixed
# budget (FUZZ_SECONDS, default 8 s each); zero crashes required. The longer campaign is
# scripts/fuzz.sh (600 s a target by default).
set -euo pipefail
cd "$(dirname "$0")/../.."
exec bash scripts/fuzz.sh "${FUZZ_SECONDS:-8}"
