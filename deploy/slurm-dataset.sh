#!/usr/bin/env bash
# Generate a handfit dataset on a Slurm cluster: one array task per shard, then one merge job.
# Slurm does the distribution; handfit only needs `--shard I/K` (sample i depends only on the
# seed and i, so the shards' bytes equal an unsharded run's).
#
#   sbatch --array=0-31 deploy/slurm-dataset.sh               # 32 shards
#   sbatch --dependency=afterok:<array job id> --export=ALL,MERGE=1 deploy/slurm-dataset.sh
#
# A shard that was preempted or timed out is simply resubmitted: --resume keeps its complete
# samples. OUT must be a shared file system visible to every node (shards write disjoint
# sample folders and their own shards/shard-I-of-K.json).
#SBATCH --job-name=handfit-dataset
#SBATCH --cpus-per-task=2
#SBATCH --mem=2G
#SBATCH --time=02:00:00
#SBATCH --output=handfit-dataset-%A_%a.log
set -euo pipefail

HANDFIT=${HANDFIT:-build/bin/handfit}
CONFIG=${CONFIG:-scenes/datasets/default.json}
COUNT=${COUNT:-100000}
OUT=${OUT:-/shared/datasets/handfit-default}
SHARDS=${SHARDS:-${SLURM_ARRAY_TASK_COUNT:-32}}

if [[ "${MERGE:-0}" == "1" ]]; then
  "$HANDFIT" dataset merge --out "$OUT"
  "$HANDFIT" dataset verify "$OUT" --jobs "${SLURM_CPUS_PER_TASK:-2}"
  exit 0
fi

"$HANDFIT" dataset --config "$CONFIG" --count "$COUNT" --out "$OUT" \
  --shard "${SLURM_ARRAY_TASK_ID}/${SHARDS}" --jobs "${SLURM_CPUS_PER_TASK:-2}" --resume --timing
