#!/usr/bin/env bash
# A private single-node Slurm cluster on this machine, for tests and for trying `socnavd --executor slurm`
# without a real cluster: its own munged (own key and socket), slurmctld and slurmd, all state under DIR,
# on ports that do not clash with a system Slurm. Needs root and Debian's slurm-wlm + munge
# (scripts/setup.sh installs them).
#
#   bash scripts/slurm-single-node.sh start DIR [CPUS]   # prints "export SLURM_CONF=DIR/slurm.conf"
#   bash scripts/slurm-single-node.sh stop DIR           # stops the three daemons it started, keeps DIR
#
# Clients (sbatch, squeue, scancel, socnavd) find this cluster through $SLURM_CONF. There is no accounting
# database: finished jobs stay visible to squeue/scontrol for MinJobAge seconds and are appended to
# DIR/jobcomp.txt.
set -euo pipefail

cmd=${1:-}
dir=${2:-}
[[ -n $cmd && -n $dir ]] || { echo "usage: $0 start|stop DIR [CPUS]" >&2; exit 2; }
dir=$(realpath -m "$dir")

stop_pidfile() {
  local f=$1 pid
  [[ -s $f ]] || return 0
  pid=$(cat "$f")
  if kill -0 "$pid" 2>/dev/null; then
    kill "$pid" 2>/dev/null || true
    for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -9 "$pid" 2>/dev/null || true
  fi
  rm -f "$f"
}

if [[ $cmd == stop ]]; then
  # Jobs first, so that no slurmstepd outlives its slurmd.
  if [[ -f $dir/slurm.conf ]]; then
    export SLURM_CONF=$dir/slurm.conf
    if timeout 10 scancel --quiet --user=root 2>/dev/null; then
      for _ in $(seq 50); do
        [[ -z $(timeout 5 squeue --noheader --format=%i 2>/dev/null) ]] && break
        sleep 0.1
      done
    fi
  fi
  stop_pidfile "$dir/slurmd.pid"
  stop_pidfile "$dir/slurmctld.pid"
  stop_pidfile "$dir/munge/munged.pid"
  exit 0
fi
[[ $cmd == start ]] || { echo "usage: $0 start|stop DIR [CPUS]" >&2; exit 2; }

for b in munged mungekey slurmctld slurmd sbatch; do
  command -v "$b" >/dev/null || { echo "slurm-single-node: $b missing (apt-get install slurm-wlm munge)" >&2; exit 1; }
done
cpus=${3:-$(nproc)}
node=$(hostname -s)
mem_mb=$(awk '/MemTotal/{print int($2/1024) - 1024}' /proc/meminfo)
# Ports from the directory name's hash, so that two clusters (two test runs) do not collide.
base=$((17000 + $(cksum <<<"$dir" | cut -d' ' -f1) % 2000 * 2))
mkdir -p "$dir"/{state,spool,munge}
chmod 0755 "$dir"  # munged (its own user) must reach its folder inside

# munged insists on a key and folders owned by its own user, unreadable by others.
chown munge:munge "$dir/munge"
chmod 0700 "$dir/munge"
if [[ ! -s $dir/munge/munge.key ]]; then
  runuser -u munge -- mungekey --create --keyfile="$dir/munge/munge.key"
fi
socket=$dir/munge/munge.socket
stop_pidfile "$dir/munge/munged.pid"
runuser -u munge -- munged --socket="$socket" --key-file="$dir/munge/munge.key" \
  --pid-file="$dir/munge/munged.pid" --seed-file="$dir/munge/munged.seed" --log-file="$dir/munge/munged.log" \
  --force
chmod 0755 "$dir/munge"  # clients (root) reach the socket; the key itself stays 0600

cat >"$dir/slurm.conf" <<EOF
# Written by scripts/slurm-single-node.sh: a private one-node cluster under $dir.
ClusterName=socnav-local
SlurmctldHost=$node(127.0.0.1)
SlurmctldPort=$base
SlurmdPort=$((base + 1))
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$socket
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/slurmctld.log
SlurmdLogFile=$dir/slurmd.log
ProctrackType=proctrack/pgid
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/filetxt
JobCompLoc=$dir/jobcomp.txt
ReturnToService=2
MinJobAge=600
KillWait=5
SlurmdTimeout=30
InactiveLimit=0
MpiDefault=none
NodeName=$node NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem_mb State=UNKNOWN
PartitionName=debug Nodes=$node Default=YES MaxTime=INFINITE State=UP OverSubscribe=NO
EOF
export SLURM_CONF=$dir/slurm.conf
stop_pidfile "$dir/slurmd.pid"
stop_pidfile "$dir/slurmctld.pid"
slurmctld -i
slurmd -N "$node"
for _ in $(seq 100); do
  if sinfo -h -o '%T' 2>/dev/null | grep -qE '^idle'; then
    echo "export SLURM_CONF=$dir/slurm.conf"
    exit 0
  fi
  sleep 0.2
done
echo "slurm-single-node: the node did not become idle; logs in $dir/slurmctld.log and $dir/slurmd.log" >&2
sinfo >&2 || true
exit 1
