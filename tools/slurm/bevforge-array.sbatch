#!/usr/bin/env bash
# One partition of a `bevforge generate` run per Slurm array task:
#   task I of N labels the whole scenes/logs dealt to it (--partition I/N) into
#   $BEV_OUT/part-I/shards/. submit.sh queues this array and a merge job after it.
# Environment (set by submit.sh with --export): BEVFORGE (binary), BEV_DATASET
# (nuscenes | argoverse), BEV_OUT (run directory). Arguments: the generate flags
# (--dataroot/--root, --version, --split, --jobs ...), passed through unchanged.
#SBATCH --job-name=bevforge-generate
#SBATCH --cpus-per-task=4
#SBATCH --output=%x-%A_%a.log
set -euo pipefail

: "${BEVFORGE:?set BEVFORGE to the bevforge binary}"
: "${BEV_DATASET:?set BEV_DATASET to nuscenes or argoverse}"
: "${BEV_OUT:?set BEV_OUT to the run directory}"
: "${SLURM_ARRAY_TASK_ID:?run as an array job (sbatch --array=0-<N-1>)}"
count="${SLURM_ARRAY_TASK_COUNT:-$((SLURM_ARRAY_TASK_MAX - SLURM_ARRAY_TASK_MIN + 1))}"

# Threads: what Slurm gave this task. A rerun of a failed task resumes its own
# partition (finished labels and shards are verified and kept).
exec "$BEVFORGE" generate "$BEV_DATASET" "$@" \
  --jobs "${SLURM_CPUS_PER_TASK:-0}" --quiet \
  --format shards --partition "${SLURM_ARRAY_TASK_ID}/${count}" \
  --out "$BEV_OUT/part-${SLURM_ARRAY_TASK_ID}"
