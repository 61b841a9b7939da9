#!/bin/bash
# SLURM job: one heap, run and measured by `flexchain heap` (the Python part of scripts/flexchain),
# which writes summary.json, heap.png, the dumps and the ParaView files into the run folder.
#
# Once, on the login node, from the repository: scripts/flexchain --help
#   (sets up .venv and builds build/liggghts; the job itself installs and builds nothing).
# Then submit from the repository root, e.g. the paper preset on 32 ranks:
#   sbatch -n 32 --export=ALL,PRESET=paper,CHAIN_LENGTH=12,MU=0.3 inputs/slurm/heap.sbatch
#
# Environment variables (all optional; the defaults are those of `flexchain heap`):
#   PRESET          quick | default | paper | lab-full            (default default)
#   CHAIN_LENGTH    beads per chain M                             (default 12)
#   MU              friction coefficient mu_s = mu_r     (default heap's: the calibrated mu of
#                   the chain length's group)
#   PROTOCOL        pour | lift | funnel                 (default heap's: the case the mu was
#                   calibrated on, or the preset's protocol)
#   SEED            seed of the chain builder                     (default 1)
#   KN              contact stiffness k_n (N/m) instead of the preset's
#   PROCESSORS      processor grids, as heap --processors: "PXxPYxPZ" or, for the lift, per
#                   phase, e.g. "settle=1x1x64 lift=1x1x64 rest=2x2x16" (docs/cluster.md)
#   RUN_DIR         the run folder (default runs/heap-<protocol>-M<M>-mu<mu>-<preset> in the
#                   repository, as scripts/flexchain heap)
#   FLEXCHAIN_REPO  the repository (default: the folder the job was submitted from)
#   TASK_FILE       a job array's heaps, one line of `heap` options per task (line k + 1 for
#                   task k): the task runs that line instead of the variables above. `sweep`,
#                   `calibrate` and `transition --slurm` write it and submit the array.
# The job runs on $SLURM_NTASKS MPI ranks with --resume: a job that is requeued, or submitted
# again with the same variables after its time limit, continues from the last restart; a
# complete run folder only prints its result. Documented in docs/slurm.md.
#SBATCH --job-name=flexchain-heap
#SBATCH --ntasks=32
#SBATCH --time=24:00:00
#SBATCH --output=%x-%j.out
set -euo pipefail
# SLURM runs a copy of this script: the repository is where the job was submitted from.
repo=${FLEXCHAIN_REPO:-${SLURM_SUBMIT_DIR:-$PWD}}
if [ -n "${TASK_FILE:-}" ]; then
  line=$(sed -n "$((SLURM_ARRAY_TASK_ID + 1))p" "$TASK_FILE")
  [ -n "$line" ] || { echo "no line $((SLURM_ARRAY_TASK_ID + 1)) in $TASK_FILE" >&2; exit 1; }
  eval "options=($line)"       # written with Python's shlex.join
else
  options=(--preset "${PRESET:-default}" --chain-length "${CHAIN_LENGTH:-12}" --seed "${SEED:-1}")
  if [ -n "${MU:-}" ]; then options+=(--mu "$MU"); fi
  if [ -n "${PROTOCOL:-}" ]; then options+=(--protocol "$PROTOCOL"); fi
  if [ -n "${KN:-}" ]; then options+=(--kn "$KN"); fi
  # shellcheck disable=SC2206  # one option value per grid
  if [ -n "${PROCESSORS:-}" ]; then options+=(--processors $PROCESSORS); fi
  if [ -n "${RUN_DIR:-}" ]; then options+=(--out "$RUN_DIR"); fi
fi
exec "$repo/.venv/bin/flexchain" heap "${options[@]}" --np "${SLURM_NTASKS:-1}" --resume
