#!/usr/bin/env bash
# dynservo sweep as a HyperQueue task array: task id K = 1..N runs shard K/N,
# every task writing into ONE output directory on a filesystem the workers share.
#
#   hyperqueue.sh SWEEP N OUT          submit N tasks, wait for them, merge
#   hyperqueue.sh --task SWEEP N OUT   what each task runs (HQ sets HQ_TASK_ID)
#   hyperqueue.sh --merge OUT          the merge alone (run it again at any time)
#
# Needs a running server and workers (`hq server start &`, `hq worker start &`,
# or `hq alloc add slurm ...`), and this script, dynservo and the paths visible
# on the workers. Edit: CPUS (cores per task, env, default 4), DYNSERVO (binary,
# env, default `dynservo`), extra `hq submit` options (--time-limit, --resource).
#
# Retries and preemption: every task passes --resume, a no-op on a fresh
# directory; otherwise it runs only the cases missing from its shard. HQ restarts
# a task whose worker died or was stopped (its allocation ended, --crash-limit),
# and the restart resumes. `hq job wait` exits 0 even when tasks failed (HQ 0.26
# sources), so the merge is the check: it exits 1 and says how many cases are missing.
# Then rerun the failed tasks:
#   hq submit --array "$(hq job task-ids JOB --filter=failed,canceled)" --cpus 4 \
#     --env DYNSERVO=/abs/dynservo -- /abs/hyperqueue.sh --task /abs/SWEEP N /abs/OUT
# or simply run `hyperqueue.sh SWEEP N OUT` again (finished shards run 0 cases).
#
# Test without HQ: docs/studies/simulate.sh hq SWEEP N DIR sets HQ_TASK_ID=1..N
# and runs `--task` mode. Tested here: `--task` mode under a real HyperQueue
# 0.27.0 server and worker (the PyPI package's LocalCluster; no `hq` binary
# could be downloaded), N=3; the `hq submit`/`hq job wait` lines below were
# checked against HQ's source but not run.
# See docs/STUDIES.md, "Running a sweep on a cluster".
set -euo pipefail

DYNSERVO=${DYNSERVO:-dynservo}

case "${1:-}" in
--task)
  SWEEP=$2 N=$3 OUT=$4
  : "${HQ_TASK_ID:?not a HyperQueue task}"
  # ---- the per-shard command (the only place it is written) ----
  # HQ sets OMP_NUM_THREADS to the number of CPUs it gave the task.
  exec "$DYNSERVO" sweep "$SWEEP" --shard "$HQ_TASK_ID/$N" \
    --jobs "${OMP_NUM_THREADS:-1}" --out "$OUT" --resume --quiet
  ;;
--merge)
  exec "$DYNSERVO" sweep merge "$2"
  ;;
"" | -h | --help)
  sed -n '2,8p' "$0"
  exit 2
  ;;
esac

[ $# -eq 3 ] || { echo "usage: $0 SWEEP N OUT" >&2; exit 2; }
SELF=$(realpath "$0")
SWEEP=$(realpath "$1") N=$2 OUT=$(realpath -m "$3")
CPUS=${CPUS:-4}
# Tasks get the worker's environment, not this shell's: pass an absolute binary.
DYNSERVO=$(command -v "$DYNSERVO") || { echo "$0: dynservo binary not found" >&2; exit 2; }

JOB=$(hq --output-mode=quiet submit --name dynservo-sweep --array "1-$N" \
  --cpus "$CPUS" --env "DYNSERVO=$DYNSERVO" \
  -- "$SELF" --task "$SWEEP" "$N" "$OUT")
echo "hq job $JOB: $N shard tasks into $OUT"
hq job wait "$JOB"
"$SELF" --merge "$OUT"
