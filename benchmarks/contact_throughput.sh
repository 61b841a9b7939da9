#!/bin/sh
# Pair-style cost per bead-step of hooke/ratio + linear vs stock hooke/stiffness + epsd2,
# measured alternately (A B B A) on one settled packing in one serial run (in.contact_throughput).
# The machine may be shared: the minimum over the runs of a model is its least disturbed cost,
# so the script reports the ratio of the minima next to the ratio of the means.
#   benchmarks/contact_throughput.sh [reps] [steps]
set -eu
here=$(cd "$(dirname "$0")" && pwd)
binary=${LIGGGHTS:-$here/../build/liggghts}
reps=${1:-4}
steps=${2:-3000}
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
    sum[model] += ns; n[model]++
    if (!(model in best) || ns < best[model]) best[model] = ns
    model = ""
  }
  END {
    a = "hooke/ratio+linear"; b = "hooke/stiffness+epsd2"
    printf "%-24s mean %7.2f  min %7.2f ns/bead-step (%d runs)\n", a, sum[a] / n[a], best[a], n[a]
    printf "%-24s mean %7.2f  min %7.2f ns/bead-step (%d runs)\n", b, sum[b] / n[b], best[b], n[b]
    printf "throughput ratio (stock time / ours): means %.3f, minima %.3f\n", (sum[b] / n[b]) / (sum[a] / n[a]), best[b] / best[a]
  }' log.bench
grep -E "^ +Step|^ +[0-9]+ +[0-9]+ " log.bench | tail -n 1 | sed 's/^/last thermo: /'
