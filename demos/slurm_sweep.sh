#!/usr/bin/env bash
# Spread a `fem-app study sweep` over a Slurm cluster: a job array whose task K of N runs share K/N
# of the sweep's runs (every compression under mpirun on the task's --ntasks ranks), then a job
# that waits for the whole array (--dependency=afterany), merges the shares into the sweep's
# tables and writes the HTML report. Manual: docs/study.md#sharding-a-sweep-over-machines.
#
# Submit from a login node, on a filesystem every compute node sees:
#     bash demos/slurm_sweep.sh CONFIG.toml RESULTS_DIR
# Environment: SHARES (array size N, default 4; at most the number of runs), FEM_APP (the fem-app
# executable, default: fem-app on PATH). The #SBATCH lines below hold the resources of ONE share:
# --ntasks is the number of MPI ranks of each run (a DEM-only sweep, stages = "precompact", runs
# its DEM on rank 0 alone: give it --ntasks=1 and more shares). `sbatch demos/slurm_sweep.sh
# CONFIG.toml RESULTS_DIR` also works: it submits the array of the --array line, without the merge.
#
# A share resumes its unfinished runs when submitted again (e.g. after hitting the time limit; N
# must stay the same, FEM_APP_SHARES gives it when the array is a single task):
#     sbatch --array=3 --export=ALL,FEM_APP_SHARES=4 demos/slurm_sweep.sh CONFIG.toml RESULTS_DIR
# The merge names every run no share has finished and then writes nothing (exit 5); submit those
# shares again, then `fem-app study merge RESULTS_DIR` and `fem-app study report RESULTS_DIR`.
#
#SBATCH --job-name=fem-app-sweep
#SBATCH --array=1-4
#SBATCH --ntasks=4
#SBATCH --time=24:00:00
#SBATCH --output=slurm-%x-%A_%a.out
set -euo pipefail

if [[ $# -ne 2 ]]; then
    echo "usage: bash $0 CONFIG.toml RESULTS_DIR" >&2
    exit 2
fi
config=$1
results=$2
fem=${FEM_APP:-fem-app}

if [[ -n ${FEM_APP_MERGE:-} ]]; then
    # the dependent job: the tables of the whole sweep from its shares, then the HTML report
    status=0
    "$fem" study merge "$results" --config "$config" || status=$?
    if [[ $status -ne 0 && $status -ne 3 ]]; then  # 3: some runs failed, the others are merged
        exit "$status"                             # 5: runs no share finished, nothing merged
    fi
    "$fem" study report "$results"
    exit "$status"
fi

if [[ -z ${SLURM_ARRAY_TASK_ID:-} ]]; then
    # on the login node: the array of shares, then the merge job once every share has ended
    shares=${SHARES:-4}
    array=$(sbatch --parsable --array="1-$shares" --export="ALL,FEM_APP_SHARES=$shares" "$0" "$config" "$results")
    array=${array%%;*}  # --parsable prints "jobid[;cluster]"
    merge=$(sbatch --parsable --dependency="afterany:$array" --ntasks=1 --job-name=fem-app-merge \
        --output="slurm-%x-%j.out" --wrap="$(printf '%q ' env FEM_APP_MERGE=1 bash "$0" "$config" "$results")")
    echo "submitted the $shares shares as job array $array, the merge and report as job ${merge%%;*}"
    exit 0
fi

# one array task: share K of N (N: the array's size, or FEM_APP_SHARES when a task is submitted again)
shares=${FEM_APP_SHARES:-$SLURM_ARRAY_TASK_COUNT}
mpirun -n "$SLURM_NTASKS" "$fem" study sweep "$config" -o "$results" --shard "$SLURM_ARRAY_TASK_ID/$shares"
