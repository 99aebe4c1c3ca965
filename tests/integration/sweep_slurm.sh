#!/usr/bin/env bash
# deploy/slurm-sweep.sh on a real single-node Slurm cluster that this test
# starts and stops itself: munged, slurmctld and slurmd on 127.0.0.1 with
# free ports, state in WORK_DIR, proctrack/linuxproc and no cgroups. The
# sweep runs as a job array of 4 shards plus a dependent merge job, with
# --wait, and the merged sweep.csv is byte for byte the unsharded one.
# Needs root (slurmd starts the jobs) and Debian's slurm-wlm and munge;
# exits 77 (skipped) without them.
#   sweep_slurm.sh BIN_DIR SOURCE_DIR WORK_DIR
set -euo pipefail
bin=$1 source_dir=$2 work=$3
for tool in munged slurmctld slurmd sbatch scontrol sinfo; do
  command -v "$tool" > /dev/null || { echo "SKIP: $tool not found (deploy/install-deps.sh installs slurm-wlm and munge)"; exit 77; }
done
[ "$(id -u)" -eq 0 ] || { echo "SKIP: a Slurm cluster of our own needs root"; exit 77; }
rm -rf "$work" && mkdir -p "$work/cluster/state" "$work/cluster/spool"
work=$(realpath "$work")
cluster="$work/cluster"
node="qcar$$"
read -r ctld_port slurmd_port < <(python3 -c '
import socket
ports = []
for _ in range(2):
    s = socket.socket(); s.bind(("127.0.0.1", 0)); ports.append(s.getsockname()[1]); s.close()
print(*ports)')

stop_cluster() {
  SLURM_CONF="$cluster/slurm.conf" timeout 10 scontrol shutdown > /dev/null 2>&1 || true
  for pidfile in "$cluster/slurmd.pid" "$cluster/slurmctld.pid" "$cluster/munged.pid"; do
    [ -s "$pidfile" ] && kill "$(cat "$pidfile")" 2> /dev/null || true
  done
  sleep 0.5
  for pidfile in "$cluster/slurmd.pid" "$cluster/slurmctld.pid" "$cluster/munged.pid"; do
    [ -s "$pidfile" ] && kill -9 "$(cat "$pidfile")" 2> /dev/null || true
  done
}
trap stop_cluster EXIT

dd if=/dev/urandom of="$cluster/munge.key" bs=1 count=1024 status=none
chmod 400 "$cluster/munge.key"
munged --force --key-file="$cluster/munge.key" --socket="$cluster/munge.socket" --pid-file="$cluster/munged.pid" \
  --log-file="$cluster/munged.log" --seed-file="$cluster/munged.seed"
cat > "$cluster/slurm.conf" <<CONF
ClusterName=qcartest
SlurmctldHost=localhost(127.0.0.1)
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
AuthType=auth/munge
AuthInfo=socket=$cluster/munge.socket
CredType=cred/munge
SlurmUser=root
SlurmdUser=root
StateSaveLocation=$cluster/state
SlurmdSpoolDir=$cluster/spool
SlurmctldPidFile=$cluster/slurmctld.pid
SlurmdPidFile=$cluster/slurmd.pid
SlurmctldLogFile=$cluster/slurmctld.log
SlurmdLogFile=$cluster/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
MpiDefault=none
ReturnToService=2
NodeName=$node NodeAddr=127.0.0.1 NodeHostname=$(hostname) CPUs=2 State=UNKNOWN
PartitionName=qcar Nodes=$node Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF="$cluster/slurm.conf"
slurmctld -i
slurmd -N "$node"
for _ in $(seq 1 100); do
  sinfo -h -o %t 2> /dev/null | grep -q idle && break
  sleep 0.2
done
sinfo -h -o %t | grep -q idle || { echo "FAIL: the Slurm node never came up"; tail -n 5 "$cluster"/*.log; exit 1; }
echo "ok: a single-node Slurm cluster is up (ports $ctld_port, $slurmd_port)"

paper="$source_dir/scenarios/paper.toml"
sweep=(--vary actuator.delay,controller.model_delay=0:0.009:0.001 --vary controller.type=sfc,dbc
       --set run.duration=0.3 --jobs 1)
timeout 120 "$bin/qcar" sweep "$paper" "${sweep[@]}" --out "$work/whole" > "$work/whole.log"
timeout 300 bash "$source_dir/deploy/slurm-sweep.sh" --shards 4 --out "$work/merged" --qcar "$bin/qcar" --wait \
  -- "$paper" "${sweep[@]}" > "$work/slurm.log" 2>&1 ||
  { echo "FAIL: slurm-sweep.sh --wait exited non-zero"; cat "$work/slurm.log"; tail -n 5 "$cluster"/slurm*.log; exit 1; }
cmp "$work/whole/sweep.csv" "$work/merged/sweep.csv" ||
  { echo "FAIL: the merged sweep.csv differs from the unsharded one"; cat "$work/slurm.log"; exit 1; }
[ "$(ls "$work/merged.shards"/slurm-*_*.out | wc -l)" -eq 4 ] ||
  { echo "FAIL: not four array tasks"; ls "$work/merged.shards"; exit 1; }
echo "ok: a job array of 4 shards and its merge job equal the unsharded sweep.csv byte for byte"
