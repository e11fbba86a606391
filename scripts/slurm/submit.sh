#!/usr/bin/env bash
# Submit a campaign to Slurm: an array of N shards, then a merge job that runs only if every
# shard succeeded (afterok).
#   scripts/slurm/submit.sh SPEC N DIR [--throttle T] [--cpus C] [--partition P] [--time T]
#                           [--bin PATH] [--wait]
# SPEC and DIR must be on a filesystem every node sees; the host-sim binary (--bin, default
# $HOST_SIM or target/release/host-sim of this checkout) must exist at the same path on every
# node. Each array task runs `host-sim campaign run SPEC --shard auto --out DIR --jobs C`, which
# reads SLURM_ARRAY_TASK_ID/COUNT; a rerun of a preempted or failed task resumes its shard.
# With --wait the script blocks until the merge job ends and fails unless DIR/campaign.csv was
# written by it (sbatch --wait alone can report 0 for a job that never ran).
set -euo pipefail
usage() { echo "usage: $0 SPEC N DIR [--throttle T] [--cpus C] [--partition P] [--time T] [--bin PATH] [--wait]" >&2; exit 2; }
[ $# -ge 3 ] || usage
spec=$(realpath "$1"); n=$2; out=$(realpath -m "$3"); shift 3
[[ "$n" =~ ^[1-9][0-9]*$ ]] || { echo "submit: N must be a positive integer, got '$n'" >&2; exit 2; }
[ -f "$spec" ] || { echo "submit: no spec file '$spec'" >&2; exit 2; }
here=$(cd "$(dirname "$0")/../.." && pwd)
bin=${HOST_SIM:-$here/target/release/host-sim}
throttle=$n; cpus=1; wait=0; extra=()
while [ $# -gt 0 ]; do
  case "$1" in
    --throttle) throttle=$2; shift 2 ;;
    --cpus) cpus=$2; shift 2 ;;
    --partition) extra+=(--partition="$2"); shift 2 ;;
    --time) extra+=(--time="$2"); shift 2 ;;
    --bin) bin=$2; shift 2 ;;
    --wait) wait=1; shift ;;
    *) usage ;;
  esac
done
[ -x "$bin" ] || { echo "submit: host-sim binary '$bin' is not executable (build it or pass --bin)" >&2; exit 2; }
"$bin" campaign plan "$spec" --calibrate 1 >/dev/null   # a bad spec fails here, not in N tasks
mkdir -p "$out/slurm"
array=$(sbatch --parsable --job-name=maglev-campaign --array="0-$((n - 1))%$throttle" \
  --cpus-per-task="$cpus" --output="$out/slurm/shard-%a.out" "${extra[@]}" \
  --wrap "exec '$bin' campaign run '$spec' --shard auto --out '$out' --jobs $cpus")
array=${array%%;*}
rm -f "$out/campaign.csv"
merge_args=(--parsable --job-name=maglev-merge --dependency="afterok:$array" --output="$out/slurm/merge.out" "${extra[@]}")
[ $wait -eq 1 ] && merge_args+=(--wait)
echo "submit: array job $array ($n shards, at most $throttle at once), merge job after it"
set +e
merge=$(sbatch "${merge_args[@]}" --wrap "exec '$bin' campaign merge '$out'"); rc=$?
set -e
echo "submit: merge job ${merge%%;*}"
if [ $wait -eq 1 ]; then
  if [ $rc -ne 0 ] || [ ! -s "$out/campaign.csv" ] || ! grep -q "merged" "$out/slurm/merge.out" 2>/dev/null; then
    echo "submit: the campaign did not complete (sbatch rc $rc); see $out/slurm/*.out" >&2
    tail -n 5 "$out"/slurm/*.out >&2 || true
    exit 1
  fi
  echo "submit: done: $(tail -n 1 "$out/slurm/merge.out")"
fi
