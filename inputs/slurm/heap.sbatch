#!/bin/bash
# Example SLURM job: one heap at the paper preset, with the same deck as scripts/flexchain heap.
#
# 1. On a login node, from the repository (build/liggghts built, .venv set up):
#      scripts/flexchain heap --preset paper --chain-length 12 --mu 0.3 \
#        --out runs/paper-M12-mu0.3 --prepare-only
# 2. Submit from the repository root, naming the run folder:
#      sbatch --export=ALL,RUN_DIR=$PWD/runs/paper-M12-mu0.3 inputs/slurm/heap.sbatch
# 3. When it is done:  scripts/flexchain repose runs/paper-M12-mu0.3/final.dump
# A job stopped by its time limit continues from the last restart when submitted again with
# RESUME=1 (the deck's restart files are kept in the run folder: see docs/heaps.md).
#SBATCH --job-name=flexchain-heap
#SBATCH --ntasks=32
#SBATCH --time=24:00:00
#SBATCH --output=%x-%j.out
set -euo pipefail
: "${RUN_DIR:?set RUN_DIR to a folder made by scripts/flexchain heap --prepare-only}"
# SLURM runs a copy of this script: the repository is where the job was submitted from.
repo=${FLEXCHAIN_REPO:-${SLURM_SUBMIT_DIR:-$PWD}}
cd "$RUN_DIR"
protocol=$("$repo/.venv/bin/python" -c 'import json; print(json.load(open("case.json"))["case"]["protocol"])')
extra=()
if [ "${RESUME:-0}" = 1 ]; then
  # The newest complete periodic restart of the phase the job was in (see heap.resume_points).
  extra=($(cd "$repo/scripts" && "$repo/.venv/bin/python" -c '
import sys
from pathlib import Path
from flexchain_tools.heap import resume_points
points = resume_points(Path(sys.argv[1]), sys.argv[2])
if points:
    phase, restart = points[0]
    print(f"-var from_restart 1 -var restart_in restart/{restart.name} -var start_phase {phase}")
' "$RUN_DIR" "$protocol"))
fi
log="log.job${SLURM_JOB_ID:-0}.liggghts"
mpirun "$repo/build/liggghts" -in "$repo/inputs/in.heap_$protocol" -log "$log" \
  $(cat deck.vars) "${extra[@]}"
