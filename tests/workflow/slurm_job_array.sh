#!/usr/bin/env bash
# workflows/slurm/batch-array.sbatch on a real one-node Slurm: this script starts munged,
# slurmctld and slurmd on this machine (Debian's slurm-wlm and munge, own key, own ports,
# own state under a temporary folder), submits a simulated cohort of 6 subjects as a job
# array of 3 shards, then the dependent --summary-only job, and requires the cohort.csv of
# `osteoscale batch` on the same cohort. Exits 77 (skipped) when Slurm or munge is not
# installed. Usage: slurm_job_array.sh OSTEOSCALE SPECIMENS SBATCH_SCRIPT WORKDIR
set -euo pipefail
tool=$1 specimens=$2 array_script=$3 work=$4
for program in munged munge slurmctld slurmd sbatch sinfo; do
  if ! command -v "$program" > /dev/null && [[ ! -x /usr/sbin/$program ]]; then
    echo "SKIP: $program is not installed (Debian: slurm-wlm and munge)"
    exit 77
  fi
done
export PATH="$PATH:/usr/sbin"
rm -rf "$work"
mkdir -p "$work"
# The daemons' files in a short path of their own: a UNIX socket's path has at most 107
# characters.
run=$(mktemp -d /tmp/osteoscale-slurm.XXXXXX)
pids=()
stop() {
  local status=$?
  for pid in "${pids[@]}"; do kill "$pid" 2> /dev/null || true; done
  sleep 1
  for pid in "${pids[@]}"; do kill -9 "$pid" 2> /dev/null || true; done
  if [[ $status -ne 0 ]]; then
    for log in "$run"/*.log "$work"/*.log; do [[ -f $log ]] && { echo "--- $log"; tail -20 "$log"; }; done
  fi
  rm -rf "$run"
  exit "$status"
}
trap stop EXIT
wait_for() {  # wait_for SECONDS DESCRIPTION COMMAND...
  local seconds=$1 what=$2
  shift 2
  for _ in $(seq $((seconds * 4))); do
    if "$@" > /dev/null 2>&1; then return 0; fi
    sleep 0.25
  done
  echo "FAIL: $what within $seconds s" >&2
  return 1
}
pid_of() { cat "$1" 2> /dev/null; }

# munge, with a key of its own.
mkdir -m 0700 "$run/munge"
head -c 1024 /dev/urandom > "$run/munge/munge.key"
chmod 0400 "$run/munge/munge.key"
socket="$run/munge/socket"
munged --force --key-file="$run/munge/munge.key" --socket="$socket" --pid-file="$run/munged.pid" \
  --log-file="$run/munged.log" --seed-file="$run/munge/seed"
wait_for 10 "munged to start" test -s "$run/munged.pid"
pids+=("$(pid_of "$run/munged.pid")")
wait_for 10 "munge to encode a credential" bash -c "munge -n -S '$socket' | unmunge -S '$socket'"

# One node, this machine, one partition; ports from the process id, to keep off others.
host=$(hostname -s)
port=$((20000 + ($$ % 20000) * 2))
user=$(id -un)
export SLURM_CONF="$run/slurm.conf"
mkdir -p "$run/state" "$run/spool"
cat > "$SLURM_CONF" << EOF
ClusterName=osteoscale-test
SlurmctldHost=$host
SlurmctldPort=$port
SlurmdPort=$((port + 1))
AuthType=auth/munge
AuthInfo=socket=$socket
CredType=cred/munge
SlurmUser=$user
SlurmdUser=$user
StateSaveLocation=$run/state
SlurmdSpoolDir=$run/spool
SlurmctldPidFile=$run/slurmctld.pid
SlurmdPidFile=$run/slurmd.pid
SlurmctldLogFile=$run/slurmctld.log
SlurmdLogFile=$run/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
MpiDefault=none
ReturnToService=2
NodeName=$host CPUs=$(nproc) RealMemory=2048 State=UNKNOWN
PartitionName=local Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
slurmctld -i
wait_for 20 "slurmctld to start" test -s "$run/slurmctld.pid"
pids+=("$(pid_of "$run/slurmctld.pid")")
slurmd
wait_for 20 "slurmd to start" test -s "$run/slurmd.pid"
pids+=("$(pid_of "$run/slurmd.pid")")
wait_for 60 "the node to come up idle" bash -c "sinfo --noheader --states=idle --format=%N | grep -qx '$host'"

# The cohort, as the array's three shards and the summary job after them.
cd "$work"
"$tool" simulate cohort --subjects 6 --seed 33 --specimens "$specimens" --output cohort > /dev/null
export OSTEOSCALE="$tool"
# One core and a little memory a task, whatever the script asks of a real cluster.
array=$(sbatch --parsable --array=1-3 --cpus-per-task=1 --mem=500M --output="$work/task-%A_%a.log" \
  "$array_script" cohort/template.toml cohort/manifest.csv by-slurm --no-render)
sbatch --wait --dependency="afterany:$array" --cpus-per-task=1 --mem=200M --output="$work/summary.log" \
  --wrap "'$tool' batch cohort/template.toml cohort/manifest.csv --output by-slurm --summary-only" > /dev/null
for task in 1 2 3; do
  log="$work/task-${array}_$task.log"
  if ! grep -q "2 subjects: 2 done" "$log"; then
    echo "FAIL: array task $task did not run its shard's 2 subjects:" >&2
    cat "$log" >&2
    exit 1
  fi
done
"$tool" batch cohort/template.toml cohort/manifest.csv --output by-batch --no-render > /dev/null
test "$(wc -l < by-slurm/cohort.csv)" -eq 13  # the header and 6 subjects x 2 bones
if ! diff by-slurm/cohort.csv by-batch/cohort.csv; then
  echo "FAIL: the Slurm job array's cohort.csv differs from osteoscale batch's" >&2
  exit 1
fi
echo "a Slurm job array of 3 shards and osteoscale batch agree: $(($(wc -l < by-batch/cohort.csv) - 1)) rows"
