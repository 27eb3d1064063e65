#!/bin/bash
# One task per shard of an isac experiment, each writing a part file to a shared directory:
#   sbatch --array=0-31 tools/slurm/isac-array.sbatch
# then one merge job once every shard has succeeded:
#   sbatch --dependency=afterok:<array job id> tools/slurm/isac-merge.sbatch
# The shard count is the array's size. Environment, with its defaults: ISAC_CONFIG
# (configs/fig4.toml), ISAC_PARTS (/shared/isac/parts), ISAC_TRIALS (the file's),
# ISAC_THREADS (the task's CPUs). A requeued task resumes from its checkpoints.
#SBATCH --job-name=isac-shard
#SBATCH --array=0-31
#SBATCH --cpus-per-task=8
#SBATCH --output=isac-shard-%A_%a.out
set -euo pipefail
shard=$((SLURM_ARRAY_TASK_ID - SLURM_ARRAY_TASK_MIN))
shards=$((SLURM_ARRAY_TASK_MAX - SLURM_ARRAY_TASK_MIN + 1))
isac run "${ISAC_CONFIG:-configs/fig4.toml}" --shard "$shard/$shards" --resume \
  --threads "${ISAC_THREADS:-${SLURM_CPUS_PER_TASK:-1}}" ${ISAC_TRIALS:+--trials "$ISAC_TRIALS"} \
  --out "${ISAC_PARTS:-/shared/isac/parts}"
