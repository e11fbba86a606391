#!/usr/bin/env bash
# A one-node Slurm cluster on this machine, for CI and for trying submit.sh on a desktop.
#   scripts/slurm/cluster.sh start DIR   # munged, slurmctld, slurmd; config and state under DIR
#   scripts/slurm/cluster.sh stop DIR    # stops exactly the daemons started from DIR
# Clients need `export SLURM_CONF=DIR/slurm.conf` (start prints it). Nothing is written to /etc.
# Needs Debian's slurmctld slurmd slurm-client munge (scripts/setup.sh installs them).
set -euo pipefail
cmd=${1:-}; D=${2:-}
[ -n "$cmd" ] && [ -n "$D" ] || { echo "usage: $0 start|stop DIR" >&2; exit 2; }
mkdir -p "$D"; D=$(cd "$D" && pwd)

stop_pid() {  # stop the daemon whose pid file is $1, if it is the program $2
  local f=$1 name=$2 pid
  [ -f "$f" ] || return 0
  pid=$(cat "$f" 2>/dev/null || true)
  [ -n "$pid" ] && [ -r "/proc/$pid/comm" ] || return 0
  [ "$(cat "/proc/$pid/comm")" = "$name" ] || return 0
  kill "$pid" 2>/dev/null || true
  for _ in $(seq 1 100); do kill -0 "$pid" 2>/dev/null || return 0; sleep 0.1; done
  kill -9 "$pid" 2>/dev/null || true
}

case "$cmd" in
start)
  mkdir -p "$D/munge" "$D/state" "$D/spool" "$D/log"
  chmod 711 "$D/munge"
  if [ ! -f "$D/munge/munge.key" ]; then
    head -c 1024 /dev/urandom >"$D/munge/munge.key"; chmod 400 "$D/munge/munge.key"
  fi
  munged --socket="$D/munge/munge.socket.2" --key-file="$D/munge/munge.key" \
    --pid-file="$D/munge/munged.pid" --log-file="$D/log/munged.log" --seed-file="$D/munge/munge.seed"
  node=$(slurmd -C | head -n 1 | sed -e 's/^NodeName=[^ ]*/NodeName=localhost NodeAddr=127.0.0.1/')
  cat >"$D/slurm.conf" <<CONF
ClusterName=ci
SlurmctldHost=localhost
SlurmUser=root
AuthInfo=socket=$D/munge/munge.socket.2
StateSaveLocation=$D/state
SlurmdSpoolDir=$D/spool
SlurmctldPidFile=$D/slurmctld.pid
SlurmdPidFile=$D/slurmd.pid
SlurmctldLogFile=$D/log/slurmctld.log
SlurmdLogFile=$D/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
MpiDefault=none
MailProg=/bin/true
ReturnToService=2
DependencyParameters=kill_invalid_depend
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerParameters=batch_sched_delay=0
$node
PartitionName=debug Nodes=localhost Default=YES MaxTime=INFINITE State=UP
CONF
  export SLURM_CONF="$D/slurm.conf"
  slurmctld -f "$SLURM_CONF"
  slurmd -f "$SLURM_CONF" -N localhost
  for _ in $(seq 1 300); do
    st=$(sinfo -h -n localhost -o %t 2>/dev/null || true)
    [ "$st" = "idle" ] && { echo "cluster: node idle; export SLURM_CONF=$SLURM_CONF"; exit 0; }
    sleep 0.1
  done
  echo "cluster: the node did not become idle (state '${st:-?}'); logs in $D/log" >&2
  exit 1
  ;;
stop)
  stop_pid "$D/slurmd.pid" slurmd
  stop_pid "$D/slurmctld.pid" slurmctld
  stop_pid "$D/munge/munged.pid" munged
  echo "cluster: stopped"
  ;;
*) echo "usage: $0 start|stop DIR" >&2; exit 2 ;;
esac
