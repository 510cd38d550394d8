#!/usr/bin/env bash
# A Slurm job array running stereo-depth on a batch of rectified stereo pairs, one shard of
# the batch per array task; every task writes into the same output folder (a shared file
# system), each pair in its own sub-folder, each shard its own summary-K-of-N files.
#
#   sbatch --array=1-8 docs/examples/stereo-depth-array.sbatch
#   stereo-depth merge -o out      # once every task has finished: the whole batch's summary
#
# Edit the four settings below, or pass them in the environment (sbatch --export=ALL,...).
#SBATCH --job-name=stereo-depth
#SBATCH --cpus-per-task=2
set -euo pipefail
LEFT="${LEFT:-seq/image_l/*.png}"     # quoted glob: stereo-depth expands it, sorted by name
RIGHT="${RIGHT:-seq/image_r/*.png}"
CALIB="${CALIB:-calib.txt}"
OUT="${OUT:-out}"
STEREO_DEPTH="${STEREO_DEPTH:-stereo-depth}"

# With --array=1-N, Slurm's task id is the shard number and the task count is N.
: "${SLURM_ARRAY_TASK_ID:?run as a Slurm job array: sbatch --array=1-N $0}"
: "${SLURM_ARRAY_TASK_COUNT:?run as a Slurm job array: sbatch --array=1-N $0}"
"$STEREO_DEPTH" --left "$LEFT" --right "$RIGHT" --calib "$CALIB" --rectified \
    --shard "$SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT" \
    --threads "${SLURM_CPUS_PER_TASK:-0}" -q -o "$OUT"
