"""`flexchain heaps-per-hour`: measure which layout of heaps on this machine's cores (heaps at
once x ranks each) makes the most heaps per hour, and store it for the studies."""
from pathlib import Path

from flexchain_tools.commands.heap import add_case_options, case_from_args
from flexchain_tools.core.errors import UserError
from flexchain_tools.running.heap import run_heap
from flexchain_tools.running.layout import (candidate_layouts, layout_path, measure_layouts,
                                            store_layout, usable_cores)
from flexchain_tools.running.liggghts import REPO_ROOT


def register(subparsers):
    parser = subparsers.add_parser(
        "heaps-per-hour", help="measure the fastest layout of a study's heaps on this machine",
        description="Run --heaps heaps of a case (the options of heap; default the pour, "
                    "M = 12, mu = 0.3) in every layout that fills this machine's cores (jobs x "
                    "ranks = cores; on 2 cores: 2 heaps at once on 1 rank each, and 1 heap on "
                    "2 ranks), print the heaps per hour of each, and store the fastest with the "
                    "CPU model and the case in layout.json in the project's cache folder: "
                    "sweep, calibrate and transition then take it as their default --jobs and "
                    "--np. Time it on a quiet machine, on the case the studies run (e.g. the "
                    "lab's lift: --protocol lift --tube-diameter 16 --aspect-ratio 10).")
    add_case_options(parser, without=("nprocs",))
    parser.add_argument("--heaps", type=int, default=4, metavar="K",
                        help="heaps per layout, seeds 1..K (default 4)")
    parser.add_argument("--out", type=Path, default=REPO_ROOT / "runs" / "heaps-per-hour",
                        help="where the heaps run, one sub-folder per layout, replaced each "
                             "time (default runs/heaps-per-hour)")
    parser.set_defaults(func=run)


def run(args, extra):
    cores = usable_cores()
    layouts = candidate_layouts(cores)
    if args.heaps < max(jobs for jobs, _ in layouts):
        raise UserError(f"--heaps must be at least {max(j for j, _ in layouts)} (the most "
                        f"heaps at once on {cores} cores), got {args.heaps}")
    case = case_from_args(args)
    rows = measure_layouts(case, args.out, args.heaps, layouts, run_heap)
    stored = store_layout(rows, case, args.heaps)
    print(f"{args.heaps} heaps of {stored['case']} (seeds {case.seed}-"
          f"{case.seed + args.heaps - 1}, {case.n_beads} beads) per layout on {cores} cores of "
          f"{stored['cpu_model']}:")
    print(f"{'heaps at once':>13} {'ranks each':>10} {'wall time (s)':>13} {'heaps/hour':>10}")
    for row in rows:
        print(f"{row['jobs']:>13} {row['np']:>10} {row['wall_s']:>13.1f} "
              f"{row['heaps_per_hour']:>10.1f}")
    print(f"fastest: {stored['jobs']} at once x {stored['np']} rank(s), stored in "
          f"{layout_path()} as the default of sweep, calibrate and transition")
    return 0
