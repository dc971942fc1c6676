#!/usr/bin/env bash
# A sweep on a SLURM cluster: N array tasks, then the merge once all of them have succeeded.
#   examples/slurm/submit.sh examples/sweeps/push-magnitude-duration.toml out/pmd 8
# The sweep file, the scenario, gait and model files it names, and the hzd-ndob binary (on PATH,
# or HZD_NDOB=/path/to/hzd-ndob) must be visible at the same paths on every node.
set -euo pipefail
sweep=${1:?usage: submit.sh SWEEP_FILE OUT_DIR SHARDS}
out=${2:?usage: submit.sh SWEEP_FILE OUT_DIR SHARDS}
n=${3:?usage: submit.sh SWEEP_FILE OUT_DIR SHARDS}
here=$(dirname "$0")
array=$(sbatch --parsable --array=1-"$n" "$here/sweep-array.sbatch" "$sweep" "$out")
sbatch --dependency=afterok:"${array%%;*}" "$here/merge.sbatch" "$sweep" "$out" "$n"
echo "submitted array job $array ($n shards) and its merge; the table will be $out/runs.csv"
