#!/usr/bin/env bash
# Campaigns on a real (one-node) Slurm cluster: scripts/slurm/cluster.sh starts munged,
# slurmctld and slurmd on this machine; scripts/slurm/submit.sh submits hil-configs/campaigns/
# ci-slurm.toml (400 cases) as a 4-shard array plus an afterok merge job and waits; the merged
# table must equal a single-process `campaign run --shard 0/1` + merge of the same spec byte for
# byte, and the percentile table too. The daemons are stopped on exit whatever happens.
set -euo pipefail
cd "$(dirname "$0")/../.."
cargo build -q --locked --profile test -p maglev-host-sim --bins
B=$(pwd)/target/debug/host-sim
spec=hil-configs/campaigns/ci-slurm.toml
work=$(mktemp -d /tmp/maglev-slurm.XXXXXX)
cleanup() { bash scripts/slurm/cluster.sh stop "$work/cluster" >/dev/null 2>&1 || true; rm -rf "$work"; }
trap cleanup EXIT
pass=0; fail=0
check() { if eval "$2"; then pass=$((pass + 1)); echo "ok: $1"; else fail=$((fail + 1)); echo "FAIL: $1"; fi; }
t0=$(date +%s)
bash scripts/slurm/cluster.sh start "$work/cluster"
export SLURM_CONF="$work/cluster/slurm.conf"
t1=$(date +%s)
check "submit.sh: 4-shard array + merge job completed" \
  "bash scripts/slurm/submit.sh $spec 4 '$work/slurm' --bin '$B' --wait"
t2=$(date +%s)
check "four shard directories with manifests" "[ \$(ls -d '$work'/slurm/shards/shard-*-of-0004 | wc -l) -eq 4 ]"
$B campaign run $spec --shard 0/1 --out "$work/single" --jobs 2 >"$work/single.log" 2>&1 || cat "$work/single.log"
$B campaign merge "$work/single" >>"$work/single.log" 2>&1 || cat "$work/single.log"
t3=$(date +%s)
check "single-process table has 401 lines" "[ \$(wc -l <'$work/single/campaign.csv') -eq 401 ]"
check "Slurm campaign.csv == single-process campaign.csv (bytes)" "cmp '$work/slurm/campaign.csv' '$work/single/campaign.csv'"
check "Slurm percentiles.csv == single-process percentiles.csv (bytes)" "cmp '$work/slurm/percentiles.csv' '$work/single/percentiles.csv'"
check "report.html embeds the band figure" "grep -q 'data:image/png;base64,' '$work/slurm/report.html'"
echo "70-slurm: cluster start $((t1 - t0)) s, Slurm campaign $((t2 - t1)) s, single process $((t3 - t2)) s"
echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
