#!/usr/bin/env bash
# Run a cluster recipe's own per-task command without the engine:
#
#   simulate.sh ENGINE SWEEP N DIR      ENGINE = slurm | k8s | hq
#
# Sets the variables the engine would set (Slurm: SLURM_ARRAY_TASK_ID=0..N-1,
# SLURM_ARRAY_TASK_COUNT=N, SLURM_CPUS_PER_TASK; Kubernetes Indexed Job:
# JOB_COMPLETION_INDEX=0..N-1 plus the Job's SHARDS/SWEEP/OUT/CPUS env;
# HyperQueue: HQ_TASK_ID=1..N, OMP_NUM_THREADS), runs the N tasks one after the
# other, then runs task 1 again as a retried task would (it must be a no-op),
# then the merge. Exits non-zero on any failure, including a merge that finds
# cases missing.
#
# Env: DYNSERVO (dynservo binary, default `dynservo` on PATH),
#      SIM_CPUS (cores per task, default 1).
set -euo pipefail

usage() { echo "usage: $0 slurm|k8s|hq SWEEP N DIR" >&2; exit 2; }
[ $# -eq 4 ] || usage
ENGINE=$1 SWEEP=$2 N=$3 DIR=$4
case "$N" in '' | *[!0-9]* | 0) usage ;; esac
HERE=$(cd "$(dirname "$0")" && pwd)
export DYNSERVO=${DYNSERVO:-dynservo}
CPUS=${SIM_CPUS:-1}
command -v "$DYNSERVO" >/dev/null || { echo "$0: dynservo binary '$DYNSERVO' not found" >&2; exit 2; }

# Lines between `# >>> NAME` and `# <<< NAME` in the Kubernetes manifest.
k8s_block() {
  local script
  script=$(sed -n "/# >>> $1/,/# <<< $1/p" "$HERE/k8s-indexed-job.yaml" | sed 's/^ *//')
  [ -n "$script" ] || { echo "$0: no '$1' block in k8s-indexed-job.yaml" >&2; exit 2; }
  printf 'set -eu\n%s\n' "$script"
}

if [ "$ENGINE" = k8s ]; then
  K8S_SHARD=$(k8s_block 'shard command')
  K8S_MERGE=$(k8s_block 'merge command')
fi

run_task() { # $1 = 0-based task number
  local i=$1
  case "$ENGINE" in
  slurm)
    env SLURM_ARRAY_TASK_ID="$i" SLURM_ARRAY_TASK_COUNT="$N" SLURM_CPUS_PER_TASK="$CPUS" \
      bash "$HERE/slurm.sbatch" "$SWEEP" "$DIR" ;;
  k8s)
    env JOB_COMPLETION_INDEX="$i" SHARDS="$N" SWEEP="$SWEEP" OUT="$DIR" CPUS="$CPUS" \
      sh -c "$K8S_SHARD" ;;
  hq)
    env HQ_TASK_ID="$((i + 1))" OMP_NUM_THREADS="$CPUS" \
      bash "$HERE/hyperqueue.sh" --task "$SWEEP" "$N" "$DIR" ;;
  *) usage ;;
  esac
}

for ((i = 0; i < N; i++)); do
  echo "simulate $ENGINE: task $((i + 1))/$N"
  run_task "$i"
done
echo "simulate $ENGINE: task 1/$N again (a retry of a finished task)"
run_task 0

echo "simulate $ENGINE: merge"
case "$ENGINE" in
slurm) "$DYNSERVO" sweep merge "$DIR" ;; # = the --wrap of the dependent job in slurm.sbatch
k8s) env OUT="$DIR" sh -c "$K8S_MERGE" ;;
hq) bash "$HERE/hyperqueue.sh" --merge "$DIR" ;;
esac
