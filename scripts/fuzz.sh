#!/usr/bin/env bash
# Run every cargo-fuzz target of fuzz/ for SECONDS each (default 600: the longer campaign; the CI
# stage scripts/test.d/45-fuzz.sh runs it with a short budget). Prints executions, executions per
# second and crashes per target and ends with `N passed, M failed` (a target passes when it ran
# and found no crash). Crash inputs are kept in fuzz/artifacts/TARGET/ and named in the output;
# the corpus grows in fuzz/corpus/TARGET/ (seeded with hil-configs/ for the scenario parser).
# Needs the nightly toolchain; installs cargo-fuzz from crates.io when it is missing.
set -uo pipefail
cd "$(dirname "$0")/.."
secs="${1:-600}"
if ! rustup toolchain list 2>/dev/null | grep -q '^nightly'; then
  echo "fuzz: no nightly toolchain (rustup toolchain install nightly)"
  echo "0 passed, 1 failed"
  exit 1
fi
if ! command -v cargo-fuzz >/dev/null 2>&1; then
  echo "fuzz: installing cargo-fuzz"
  cargo install cargo-fuzz --locked -q || { echo "0 passed, 1 failed"; exit 1; }
fi
cd fuzz
# -a: debug assertions on (integer overflow is a finding too).
build_log=$(mktemp)
if ! cargo +nightly fuzz build -a >"$build_log" 2>&1; then
  tail -n 30 "$build_log"
  echo "fuzz: build failed"
  echo "0 passed, 1 failed"
  exit 1
fi
rm -f "$build_log"
passed=0
failed=0
for target in $(cargo +nightly fuzz list); do
  corpus="corpus/$target"
  mkdir -p "$corpus" "artifacts/$target"
  seeds=()
  [ "$target" = scenario_toml ] && seeds=(../hil-configs)
  log=$(mktemp)
  cargo +nightly fuzz run -a "$target" "$corpus" "${seeds[@]}" -- \
    -max_total_time="$secs" -print_final_stats=1 -artifact_prefix="artifacts/$target/" >"$log" 2>&1
  rc=$?
  execs=$(grep -oP 'stat::number_of_executed_units:\s*\K[0-9]+' "$log" | tail -n 1)
  rate=$(grep -oP 'stat::average_exec_per_sec:\s*\K[0-9]+' "$log" | tail -n 1)
  crashes=$(grep -cE '^==[0-9]+== ERROR|panicked at|deadly signal' "$log")
  echo "fuzz $target: ${execs:-0} executions, ${rate:-0}/s, $crashes crashes (${secs} s, corpus $(ls "$corpus" | wc -l))"
  if [ "$rc" -eq 0 ] && [ "$crashes" -eq 0 ] && [ -n "$execs" ]; then
    passed=$((passed + 1))
  else
    failed=$((failed + 1))
    grep -E 'panicked at|ERROR|SUMMARY|Test unit written' "$log" | head -n 10
  fi
  rm -f "$log"
done
echo "$passed passed, $failed failed"
[ "$failed" -eq 0 ]
