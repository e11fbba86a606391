#!/usr/bin/env bash
# The project's one test command (README; .ci/run calls it).
# Runs setup, then every stage in scripts/test.d/ in order; fails if any stage fails.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
failed=()
for stage in scripts/test.d/*.sh; do
  echo "=== test stage: $(basename "$stage")"
  start=$(date +%s)
  if bash "$stage"; then
    echo "=== stage $(basename "$stage") passed in $(( $(date +%s) - start )) s"
  else
    echo "=== stage $(basename "$stage") FAILED"
    failed+=("$(basename "$stage")")
  fi
done
if [ ${#failed[@]} -gt 0 ]; then
  echo "test.sh: failed stages: ${failed[*]}"
  exit 1
fi
echo "test.sh: all stages passed"
