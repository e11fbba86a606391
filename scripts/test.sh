#!/usr/bin/env bash
# The project's one test command (README; .ci/run calls it).
# Runs setup, then every stage in scripts/test.d/ in order; fails if any stage fails.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
# CI builds once from clean: incremental caches only cost disk (several GB over all stages).
export CARGO_INCREMENTAL="${CARGO_INCREMENTAL:-0}"
failed=()
du_report() { du -sh target firmware/boards/*/target 2>/dev/null | tr '\n' ' '; df -h --output=avail . | tail -1; }
for stage in scripts/test.d/*.sh; do
  echo "=== test stage: $(basename "$stage")"
  start=$(date +%s)
  if bash "$stage"; then
    echo "=== stage $(basename "$stage") passed in $(( $(date +%s) - start )) s"
  else
    echo "=== stage $(basename "$stage") FAILED"
    failed+=("$(basename "$stage")")
  fi
  echo "=== disk: build outputs $(du_report) free"
done
if [ ${#failed[@]} -gt 0 ]; then
  echo "test.sh: failed stages: ${failed[*]}"
  exit 1
fi
echo "test.sh: all stages passed"
