"""`flexchain transition`: the column-to-pile transition over chain length x aspect ratio."""
import argparse

from flexchain_tools.commands.heap import check_replicas
from flexchain_tools.commands.sweep import add_sweep_options, grid_cases, study_layout, study_runner
from flexchain_tools.core.errors import UserError
from flexchain_tools.studies.study import record_command
from flexchain_tools.studies.sweep import run_sweep, write_results
from flexchain_tools.studies.transition import write_transition

DESCRIPTION = """\
Run the lift at every --chain-length x --aspect-ratio (the settled column's H/D) with
--replicas chain seeds, and find, per chain length, the critical aspect ratio at which half of
the replicas collapse into piles (linear in the pile fraction between the two aspect ratios
that bracket one half; said plainly when none do). Writes transition.csv (M, H/D, seed, regime,
height ratio, angle, the H/D the settle reached), transition.json (the critical aspect ratios),
transition.png (height ratio against H/D, one curve per M), results.csv and command.txt into
--out. Resumable like sweep.

example:
  scripts/flexchain transition --chain-length 1 12 24 --aspect-ratio 0.5 1 2 4 8 --replicas 2
"""


def register(subparsers):
    parser = subparsers.add_parser(
        "transition", help="the column-to-pile transition: regime against aspect ratio",
        description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_sweep_options(parser, "transition", replicas=2,
                      lists=("chain_length", "aspect_ratio"), without=("protocol", "base"))
    parser.set_defaults(func=run, protocol="lift")    # only the lift has a settled column


def run(args, extra):
    check_replicas(args.replicas)
    if not args.aspect_ratio or len(args.aspect_ratio) < 2:
        raise UserError("--aspect-ratio needs at least 2 values to bracket a transition")
    layout = study_layout(args)
    cases = grid_cases(args)
    args.out.mkdir(parents=True, exist_ok=True)
    record_command(args.out, args.argv)
    results = write_results(run_sweep(cases, args.out, replicas=args.replicas,
                                      runner=study_runner(args, layout, args.out),
                                      allow_mixed=args.allow_mixed), args.out)
    critical = write_transition(results, args.out)
    for m, entry in critical.items():
        fractions = ", ".join(f"H/D {p['reached']:.3g}: {p['piles']:.2f}" for p in entry["points"])
        value = entry["critical_aspect_ratio"]
        print(f"M = {m}: pile fraction {fractions}")
        print("  critical aspect ratio: "
              + (f"{value:.3g}" if value is not None else entry["note"]))
    print(f"results: {args.out / 'transition.csv'}, {args.out / 'transition.png'}")
    return 0 if (results["regime"] == "failed").sum() == 0 else 1
