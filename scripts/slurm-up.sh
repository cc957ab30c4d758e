#!/usr/bin/env bash
# Starts a single-node Slurm on this machine for grain's Slurm tests and examples: munge (when
# none is running), slurmctld and slurmd on the loopback, configured in a folder of its own
# (default build/slurm; GRAIN_SLURM_DIR to change it), and waits until the node is idle.
# scripts/slurm-down.sh stops exactly what this started. Needs root (the daemons run as root)
# and Debian's slurm-wlm and munge (scripts/setup.sh installs them).
#
#   scripts/slurm-up.sh            # prints the line to use the cluster: export SLURM_CONF=...
#   eval "$(scripts/slurm-up.sh)"  # and sets it
#
# Exit 0: the node is idle. Exit 3: Slurm cannot start here (the reason is on stderr and in
# $GRAIN_SLURM_DIR/unavailable, which the tests read to skip with it). Exit 1: it started
# and did not come up.
set -uo pipefail
cd "$(dirname "$0")/.."
dir=$(realpath -m "${GRAIN_SLURM_DIR:-build/slurm}")
mkdir -p "$dir"
rm -f "$dir/unavailable"

unavailable() {
  echo "slurm-up: Slurm cannot start here: $*" >&2
  echo "$*" >"$dir/unavailable"
  exit 3
}

[ "$(id -u)" -eq 0 ] || unavailable "not root (slurmctld and slurmd run as root here; CI runs as root)"
for command in slurmctld slurmd munged sbatch scontrol; do
  command -v "$command" >/dev/null 2>&1 || unavailable "$command is not installed (scripts/setup.sh installs slurm-wlm and munge)"
done

export SLURM_CONF="$dir/slurm.conf"
host=$(hostname -s)

# Already up (an earlier slurm-up.sh that slurm-down.sh has not stopped): nothing to start.
if [ -f "$dir/started" ] && scontrol ping 2>/dev/null | grep -q UP; then
  echo "export SLURM_CONF=$SLURM_CONF"
  exit 0
fi

# munge: Slurm's authentication. Debian's key is made when the package installs; one
# munged serves every Slurm on the machine, so a running one is used and left alone.
: >"$dir/started"
if ! munge -n 2>/dev/null | unmunge >/dev/null 2>&1; then
  [ -f /etc/munge/munge.key ] || unavailable "/etc/munge/munge.key is missing (reinstall munge)"
  mkdir -p /run/munge /var/log/munge /var/lib/munge
  chmod 755 /run/munge  # the clients (sbatch as any user) reach its socket
  munged --force >"$dir/munged.out" 2>&1 || unavailable "munged did not start: $(tail -1 "$dir/munged.out")"
  echo "munged $(cat /run/munge/munged.pid 2>/dev/null)" >>"$dir/started"
  for _ in $(seq 50); do munge -n 2>/dev/null | unmunge >/dev/null 2>&1 && break; sleep 0.1; done
fi

cpus=$(nproc)
memory=$(awk '/MemTotal/ { printf "%d", $2 / 1024 * 0.9 }' /proc/meminfo)
mkdir -p "$dir/state" "$dir/spool"
cat >"$SLURM_CONF" <<CONF
# Written by scripts/slurm-up.sh: one node, this machine, on the loopback.
ClusterName=grain
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
SchedulerType=sched/backfill
SchedulerParameters=batch_sched_delay=0,sched_min_interval=0
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
ReturnToService=2
MinJobAge=600
KillWait=5
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/slurmctld.log
SlurmdLogFile=$dir/slurmd.log
SlurmctldPort=6817
SlurmdPort=6818
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$memory State=UNKNOWN
PartitionName=grain Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF

slurmctld -f "$SLURM_CONF" -c -i >"$dir/slurmctld.out" 2>&1 || unavailable "slurmctld did not start: $(tail -2 "$dir/slurmctld.out" "$dir/slurmctld.log" 2>/dev/null | tr '\n' ' ')"
for _ in $(seq 100); do [ -s "$dir/slurmctld.pid" ] && break; sleep 0.1; done
echo "slurmctld $(cat "$dir/slurmctld.pid")" >>"$dir/started"
slurmd -f "$SLURM_CONF" >"$dir/slurmd.out" 2>&1 || unavailable "slurmd did not start: $(tail -2 "$dir/slurmd.out" "$dir/slurmd.log" 2>/dev/null | tr '\n' ' ')"
for _ in $(seq 100); do [ -s "$dir/slurmd.pid" ] && break; sleep 0.1; done
echo "slurmd $(cat "$dir/slurmd.pid")" >>"$dir/started"

for _ in $(seq 300); do
  state=$(sinfo -h -n "$host" -o %T 2>/dev/null)
  if [ "$state" = "idle" ]; then
    echo "slurm-up: node $host idle ($cpus CPUs, $memory MB) in partition grain; log and state in $dir" >&2
    echo "export SLURM_CONF=$SLURM_CONF"
    exit 0
  fi
  sleep 0.1
done
echo "slurm-up: the node did not become idle in 30 s (state '${state:-none}'); see $dir/slurmctld.log and $dir/slurmd.log" >&2
exit 1
