#!/usr/bin/env bash
# Merge the shards of sweep-array.sbatch into OUT/runs.csv and the survival map; refuses shards
# of another sweep, scenario, model or gait, edited rows, and missing or doubled runs.
#SBATCH --job-name=hzd-merge
#SBATCH --cpus-per-task=1
#SBATCH --time=00:10:00
#SBATCH --output=%x-%j.log
set -euo pipefail
sweep=${1:?usage: merge.sbatch SWEEP_FILE OUT_DIR SHARDS}
out=${2:?usage: merge.sbatch SWEEP_FILE OUT_DIR SHARDS}
n=${3:?usage: merge.sbatch SWEEP_FILE OUT_DIR SHARDS}
bin=${HZD_NDOB:-hzd-ndob}
shards=()
for i in $(seq 1 "$n"); do shards+=("$out/runs.shard-$i-of-$n.csv"); done
"$bin" merge-shards "$sweep" "${shards[@]}" --out "$out"
