#!/bin/bash
# dynservo sweep as a Slurm job array: one array task per shard, every shard
# writing into ONE output directory on the shared filesystem.
#
# Edit: --array (0-(N-1) for N shards), --cpus-per-task, --time, --partition.
#
# Submit the shards, then the merge as a dependent job (paths on the shared FS):
#   JOBID=$(sbatch --parsable slurm.sbatch /shared/study.toml /shared/sweeps/study)
#   sbatch --dependency=afterok:${JOBID%%;*} --job-name=dynservo-merge \
#          --cpus-per-task=1 --time=00:30:00 --output=dynservo-merge-%j.out \
#          --wrap "dynservo sweep merge /shared/sweeps/study"
# `dynservo sweep merge DIR` exits 1 (and names the missing count) if any case is
# missing; it can be run again by hand at any time.
#
# Retries and preemption: the task command always passes --resume, which is a
# no-op on a fresh directory and re-runs only the cases missing from this shard
# (rows are journalled as they finish, so a task killed by preemption, a node
# failure or its time limit loses at most the cases in flight). --requeue lets
# Slurm requeue a preempted task; --open-mode=append keeps the first attempt's log.
# A task that FAILED (non-zero exit) makes afterok unsatisfiable: fix the cause,
# `scancel` the pending merge job, resubmit (all of it is fine: finished shards
# run 0 cases), then merge. If you resubmit only some indices
# (`sbatch --array=3,5 ...`), Slurm sets SLURM_ARRAY_TASK_COUNT to 2, so pass the
# real shard count: `sbatch --array=3,5 --export=ALL,SHARDS=8 slurm.sbatch ...`.
#
# Test without Slurm: docs/studies/simulate.sh slurm SWEEP N DIR runs this file
# with the SLURM_* variables set by hand. Tested here on a real single-node
# Slurm 22.05 cluster (Debian 12 slurm-wlm) with N=3; see docs/STUDIES.md,
# "Running a sweep on a cluster".
#
#SBATCH --job-name=dynservo-sweep
#SBATCH --array=0-7
#SBATCH --cpus-per-task=4
#SBATCH --time=02:00:00
#SBATCH --requeue
#SBATCH --open-mode=append
#SBATCH --output=dynservo-sweep-%A_%a.out

set -euo pipefail

SWEEP=${1:?usage: sbatch slurm.sbatch SWEEP_FILE OUT_DIR}
OUT=${2:?usage: sbatch slurm.sbatch SWEEP_FILE OUT_DIR}
DYNSERVO=${DYNSERVO:-dynservo}
: "${SLURM_ARRAY_TASK_ID:?not a Slurm array task (submit with sbatch --array)}"
SHARDS=${SHARDS:-${SLURM_ARRAY_TASK_COUNT:?SLURM_ARRAY_TASK_COUNT unset}}

# ---- the per-shard command (the only place it is written) ----
exec "$DYNSERVO" sweep "$SWEEP" --shard "$((SLURM_ARRAY_TASK_ID + 1))/$SHARDS" \
  --jobs "${SLURM_CPUS_PER_TASK:-1}" --out "$OUT" --resume --quiet
