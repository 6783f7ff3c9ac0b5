#!/bin/bash
# A parameter sweep on a Slurm cluster: one array task per shard of the grid, then one job that
# merges the shards' summaries. Run it from the repository root, outside a job:
#
#   bash examples/sweep_slurm.sh          # submits the array (8 shards) and the merge job
#
# Each array task solves the points with index % 8 == task - 1 in worker processes (one per
# CPU of the task) and writes results/squat-sweep/shard-<task>/. A task that is requeued or
# resubmitted continues where it stopped (--resume: finished points are kept, at most the
# points in flight are lost). The merge job writes results/squat-sweep/{summary.csv,
# summary.json,objective.svg}. Failed points (exit code 1) do not stop the merge.
#SBATCH --job-name=ocp-sweep
#SBATCH --array=1-8
#SBATCH --cpus-per-task=4
#SBATCH --mem-per-cpu=1G
#SBATCH --time=01:00:00
#SBATCH --output=slurm-%x-%A_%a.out
set -euo pipefail

OCP=${OCP:-target/release/ocp}
OUT=${OUT:-results/squat-sweep}
SHARDS=${SHARDS:-8}   # keep equal to the --array range above
Q1=${Q1:-25:45:1deg}   # the via angles swept (scripts/test_slurm.sh sets a small grid)
Q2=${Q2:-55:75:1deg}

if [[ -z "${SLURM_ARRAY_TASK_ID:-}" ]]; then
    # not inside an array task: submit the array, and the merge after all its tasks ended
    jid=$(sbatch --parsable "$0")
    sbatch --dependency="afterany:${jid}" --job-name=ocp-sweep-merge \
        --output="slurm-%x-%j.out" \
        --wrap="${OCP} sweep merge ${OUT}/shard-* -o ${OUT}"
    echo "submitted array job ${jid} and its merge job"
    exit 0
fi

I=${SLURM_ARRAY_TASK_ID}
exec "${OCP}" sweep problems/squat.yaml \
    --set "phases.down.states.q1.final=${Q1}" \
    --set "phases.down.states.q2.final=${Q2}" \
    --shard "${I}/${SHARDS}" -j "${SLURM_CPUS_PER_TASK:-1}" --resume \
    -o "${OUT}/shard-${I}"
