#!/usr/bin/env bash
# One shard of a sweep per SLURM array task. Submit with submit.sh (or by hand:
#   sbatch --array=1-8 sweep-array.sbatch SWEEP OUT
# then merge.sbatch SWEEP OUT 8 after the array has finished).
#SBATCH --job-name=hzd-sweep
#SBATCH --cpus-per-task=4
#SBATCH --time=01:00:00
#SBATCH --output=%x-%A_%a.log
set -euo pipefail
sweep=${1:?usage: sweep-array.sbatch SWEEP_FILE OUT_DIR}
out=${2:?usage: sweep-array.sbatch SWEEP_FILE OUT_DIR}
bin=${HZD_NDOB:-hzd-ndob}
# Task i of n runs the i-th contiguous slice of the runs into OUT/runs.shard-i-of-n.csv (+ .json).
i=${SLURM_ARRAY_TASK_ID:?run as an array job (sbatch --array=1-N)}
n=${SLURM_ARRAY_TASK_COUNT:?run as an array job (sbatch --array=1-N)}
"$bin" sweep "$sweep" --out "$out" --shard "$i/$n" --threads "${SLURM_CPUS_PER_TASK:-1}"
