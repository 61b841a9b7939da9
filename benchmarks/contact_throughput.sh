#!/bin/sh
# Pair-style cost per bead-step of hooke/ratio + linear vs stock hooke/stiffness + epsd2,
# measured alternately on one settled packing in one serial run (see in.contact_throughput).
#   benchmarks/contact_throughput.sh [reps] [steps]
set -eu
here=$(cd "$(dirname "$0")" && pwd)
binary=${LIGGGHTS:-$here/../build/liggghts}
reps=${1:-3}
steps=${2:-5000}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"
"$binary" -in "$here/in.contact_throughput" -var reps "$reps" -var steps "$steps" -log log.bench > screen.txt
if grep -q unoptimized log.bench; then echo "WARNING: an unoptimized contact model ran" >&2; fi
# after each "TIMED <model> rep <k>" marker: the atom count and the Pair time of that run
awk -v steps="$steps" '
  /^TIMED / { model = $2; rep = $4; next }
  model != "" && /^Loop time of/ { for (i = 1; i < NF; i++) if ($i == "with") natoms = $(i+1) }
  model != "" && /^Pair  time/ {
    t = $5; ns = 1e9 * t / (steps * natoms)
    printf "%-24s rep %s  Pair %8.3f s  %7.2f ns/bead-step\n", model, rep, t, ns
    sum[model] += ns; n[model]++; model = ""
  }
  END {
    r = sum["hooke/ratio+linear"] / n["hooke/ratio+linear"]
    s = sum["hooke/stiffness+epsd2"] / n["hooke/stiffness+epsd2"]
    printf "mean hooke/ratio+linear     %7.2f ns/bead-step\n", r
    printf "mean hooke/stiffness+epsd2  %7.2f ns/bead-step\n", s
    printf "throughput ratio (stock time / ours) %.3f\n", s / r
  }' log.bench
grep -E "^ +Step|^ +[0-9]+ +[0-9]+ " log.bench | tail -n 1 | sed 's/^/last thermo: /'
