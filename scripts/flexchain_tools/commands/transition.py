"""`flexchain transition`: the column-to-pile transition over chain length x aspect ratio."""
import argparse

from flexchain_tools.commands.heap import check_replicas
from flexchain_tools.commands.sweep import (add_sweep_options, grid_cases, study_layout,
                                            study_processors, study_runner,
                                            write_as_cases_complete)
from flexchain_tools.core.errors import UserError
from flexchain_tools.studies.study import record_command
from flexchain_tools.studies.sweep import run_sweep, write_results
from flexchain_tools.studies.transition import write_transition

DESCRIPTION = """\
Run the lift at every --chain-length x --aspect-ratio (the settled column's H/D) with
--replicas chain seeds, and find, per chain length, the critical aspect ratio at which half of
the replicas collapse into cones: the bracket, the first pair of aspect ratios between which the
cone fraction rises through one half, and in it the midpoint of a logistic fit in ln(H/D) to
every replica (said plainly when nothing brackets it). A pile whose sectors' slopes spread by
more than 8 deg is a column that toppled to one side, no cone: its flank slope is reported
apart. Above the transition, the plateau angle is the cones' mean over the aspect ratios whose
angles agree within 2 standard errors. Writes transition.csv (M, H/D, seed, regime, shape,
height ratio, angle, flank slope, sector spread, offset of the heap's axis, the H/D the settle
reached), transition.json, transition.png (theta/90 deg against H/D, a standing column at 1,
and the height ratio; one curve per M), results.csv and command.txt into --out. Resumable like
sweep. See docs/repose.md, "Shapes of the transition".

example:
  scripts/flexchain transition --tube-diameter 16 --chain-length 1 4 12 24 --aspect-ratio 1 2 4 8 16
"""


def register(subparsers):
    parser = subparsers.add_parser(
        "transition", help="the column-to-pile transition: the heap's shape against aspect ratio",
        description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_sweep_options(parser, "transition", replicas=2,
                      lists=("chain_length", "aspect_ratio"), without=("protocol", "base", "feed_beads"))
    parser.set_defaults(func=run, protocol="lift")    # only the lift has a settled column


def run(args, extra):
    check_replicas(args.replicas)
    if not args.aspect_ratio or len(args.aspect_ratio) < 2:
        raise UserError("--aspect-ratio needs at least 2 values to bracket a transition")
    layout = study_layout(args)
    cases = grid_cases(args)
    processors = study_processors(args, cases)
    args.out.mkdir(parents=True, exist_ok=True)
    record_command(args.out, args.argv)
    as_cases_complete = write_as_cases_complete(
        args.out, cases, also=lambda so_far: write_transition(so_far, args.out))
    results = write_results(run_sweep(cases, args.out, replicas=args.replicas,
                                      runner=study_runner(args, layout, args.out, processors),
                                      allow_mixed=args.allow_mixed, processors=processors,
                                      on_cases_complete=as_cases_complete),
                            args.out)
    critical = write_transition(results, args.out)
    for m, entry in critical.items():
        print_transition(m, entry)
    print(f"results: {args.out / 'transition.csv'}, {args.out / 'transition.png'}")
    return 0 if (results["regime"] == "failed").sum() == 0 else 1


def print_transition(m, entry):
    """Per M: the cone fraction at each H/D, the critical H/D in its bracket, the plateau angle
    and the toppled columns."""
    fractions = ", ".join(f"H/D {p['reached']:.3g}: {p['cones']:.2f}" for p in entry["points"])
    print(f"M = {m}: cone fraction {fractions}")
    value = entry["critical_aspect_ratio"]
    if value is None:
        print(f"  critical aspect ratio: {entry['note']}")
    else:
        low, high = entry["bracket"]
        print(f"  critical aspect ratio: {value:.3g} (between {low:.3g} and {high:.3g}; "
              f"{entry['critical_method']})")
    if entry["plateau_angle_deg"] is None:
        print(f"  plateau angle: {entry['plateau_note']}")
    else:
        print(f"  plateau angle: {entry['plateau_angle_deg']:.2f} +- "
              f"{entry['plateau_angle_sem_deg']:.2f} deg ({entry['plateau_note']})")
    if entry["n_toppled"]:
        sem = entry["toppled_flank_sem_deg"]
        print(f"  toppled columns: {entry['n_toppled']}, mean flank slope "
              f"{entry['toppled_flank_mean_deg']:.1f}"
              + (f" +- {sem:.1f}" if sem is not None else "") + " deg (not an angle of repose)")
