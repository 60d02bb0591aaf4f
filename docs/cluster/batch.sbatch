#!/bin/bash
# ratbrdf batch as a Slurm job array: one array task per shard.
#
#   sbatch --array=0-2 batch.sbatch MANIFEST.toml OUTDIR
#
# runs shards 0/3, 1/3 and 2/3 of the manifest (the shard count is the
# array's size; any contiguous range works, e.g. --array=1-3). OUTDIR must
# be on a filesystem every node sees. Tasks may run in any order, at once or
# one by one; a task that is killed or requeued redoes only its unfinished
# jobs when it runs again. Afterwards:
#
#   ratbrdf batch merge OUTDIR --pack OUTDIR/materials.rbpack
#
# Set RATBRDF to the binary's path if it is not on the nodes' PATH.
#SBATCH --job-name=ratbrdf-batch
#SBATCH --cpus-per-task=2
#SBATCH --mem-per-cpu=2G
#SBATCH --output=ratbrdf-batch-%A_%a.log
set -euo pipefail
manifest=${1:?usage: sbatch --array=0-N batch.sbatch MANIFEST.toml OUTDIR}
outdir=${2:?usage: sbatch --array=0-N batch.sbatch MANIFEST.toml OUTDIR}
# Each fit uses the CPUs Slurm gave the task; --shard auto reads
# SLURM_ARRAY_TASK_ID, SLURM_ARRAY_TASK_MIN/MAX and SLURM_ARRAY_TASK_COUNT.
exec "${RATBRDF:-ratbrdf}" batch "$manifest" -o "$outdir" --shard auto --threads "${SLURM_CPUS_PER_TASK:-0}"
