"""`flexchain sweep`: heaps with replicas over a grid of chain lengths, friction coefficients,
bead counts, lift speeds, stiffnesses and aspect ratios."""
import itertools
from pathlib import Path

from flexchain_tools.commands.heap import (GRID_OPTIONS, add_case_options, case_from_args,
                                           check_replicas)
from flexchain_tools.errors import UserError
from flexchain_tools.heap_case import case_name
from flexchain_tools.liggghts import REPO_ROOT
from flexchain_tools.study import record_command
from flexchain_tools.sweep import run_sweep, write_results


def add_sweep_options(parser, default_out, replicas=3, least=1, lists=GRID_OPTIONS, without=()):
    """The options of a sweep-based study: the case options (those in `lists` take lists),
    --replicas, --out."""
    add_case_options(parser, lists=lists, without=without)
    parser.add_argument("--replicas", type=int, default=replicas, metavar="K",
                        help=f"chain seeds per case: replica k uses seed + k - 1 (default "
                             f"{replicas}{'' if least < 2 else '; at least 2'})")
    parser.add_argument("--out", type=Path,
                        default=REPO_ROOT / "runs" / default_out if "<" not in default_out
                        else None,
                        help=f"study folder, one sub-folder per case (default runs/{default_out})")
    parser.add_argument("--allow-mixed", action="store_true",
                        help="keep the replicas in --out that another code version made (or "
                             "that record none) beside this version's, instead of refusing; "
                             "the plots draw their cases open (docs/heaps.md, \"Provenance\")")


def grid_cases(args, **fixed) -> list:
    """The product of the list options' values, as validated cases (an option not given takes
    the preset's value; `fixed` sets options the command left out)."""
    if args.nprocs < 1:
        raise UserError(f"--np must be at least 1, got {args.nprocs}")
    lists = {name: [fixed[name]] if name in fixed else _as_list(getattr(args, name))
             for name in GRID_OPTIONS}
    cases = [case_from_args(args, **dict(zip(lists, values)))
             for values in itertools.product(*lists.values())]
    if len({case_name(case) for case in cases}) < len(cases):
        raise UserError("the grid holds the same case twice: give each value once")
    return cases


def _as_list(value):
    return value if isinstance(value, list) else [value]


def register(subparsers):
    parser = subparsers.add_parser(
        "sweep", help="run heaps with replicas over a grid, collect results.csv",
        description="Run `heap` with --replicas chain seeds for every combination of the listed "
                    "values (--chain-length, --mu, --beads, --lift-speed, --kn, --aspect-ratio). "
                    "Resumable: complete replicas (with summary.json, or listed in the folder's "
                    "results.csv) are skipped, started ones continued. Writes results.csv (one "
                    "row per replica, one aggregate row per case), repose_vs_M.png (mean +- "
                    "standard error), repose_vs_<parameter>.png for each other parameter "
                    "varied, and command.txt into --out.")
    add_sweep_options(parser, "sweep")
    parser.set_defaults(func=run)


def run(args, extra):
    check_replicas(args.replicas)
    cases = grid_cases(args)
    args.out.mkdir(parents=True, exist_ok=True)
    record_command(args.out, args.argv)
    results = run_sweep(cases, args.out, replicas=args.replicas, nprocs=args.nprocs,
                        allow_mixed=args.allow_mixed)
    write_results(results, args.out)
    shown = results[["chain_length", "mu", "n_beads", "aspect_ratio", "row", "seed", "regime",
                     "angle_of_repose_deg", "angle_sem_deg", "height_ratio"]]
    print(shown.to_string(index=False))
    print(f"results: {args.out / 'results.csv'}, {args.out / 'repose_vs_M.png'}")
    return 0 if (results["regime"] == "failed").sum() == 0 else 1
