"""`flexchain calibrate`: the friction coefficient mu = mu_s = mu_r that gives measured angles."""
import json
import math

from flexchain_tools.core.atomic import write_text_atomic
from flexchain_tools.studies.calibrate import MAX_EVALUATIONS, MU_RANGE, Estimate, calibrate, \
    plot_calibration, round_mu
from flexchain_tools.commands.heap import check_replicas
from flexchain_tools.commands.sweep import (add_sweep_options, grid_cases, study_layout,
                                            study_processors, study_runner)
from flexchain_tools.core.errors import UserError
from flexchain_tools.running.liggghts import REPO_ROOT
from flexchain_tools.studies.study import record_command
from flexchain_tools.studies.sweep import run_sweep, write_results

DESCRIPTION = """\
Calibrate mu = mu_s = mu_r by the procedure of the model's source (section 5): find the friction
coefficient at which the heaps' angle of repose, measured with replicas, matches the target
angle of each chain length. It brackets mu on --mu-range and refines it by regula falsi on the
measured angle until the target lies within the standard error, each evaluation's taken from the
replicas' SD pooled over all evaluations of its chain length. mu and its uncertainty come from a
least-squares line through every heap of the final bracket; with several chain lengths, one mu
for all, weighted by each line's standard error (see docs/validation.md). Each
evaluation is a sweep case per chain length with --replicas seeds in --out: a second call with
the same options continues where the first stopped. Writes calibration.json (mu, its
uncertainty, every evaluation), calibration.png, results.csv and command.txt into --out.

examples:
  scripts/flexchain calibrate --chain-length 1 --target-angle 26
  scripts/flexchain calibrate --chain-length 4 12 24 --target-angle 38 44 47
"""


def register(subparsers):
    import argparse
    parser = subparsers.add_parser(
        "calibrate", help="calibrate mu_s = mu_r against target angles of repose",
        description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_sweep_options(parser, "calibrate-<preset>-M<M...>-a<angles...>", lists=("chain_length",),
                      without=("mu",), least=2)
    parser.add_argument("--target-angle", nargs="+", required=True, metavar="DEG",
                        help="the measured angle of repose of each --chain-length (deg)")
    parser.add_argument("--mu-range", type=float, nargs=2, default=MU_RANGE,
                        metavar=("LOW", "HIGH"),
                        help=f"where mu is bracketed (default {MU_RANGE[0]:g} {MU_RANGE[1]:g})")
    parser.add_argument("--max-evaluations", type=int, default=MAX_EVALUATIONS, metavar="N",
                        help=f"most values of mu to try, the two ends included (default "
                             f"{MAX_EVALUATIONS})")
    parser.add_argument("--known-mu", type=float, metavar="MU",
                        help="a round trip: the target angles were measured at this mu; "
                             "calibration.json records it and whether the calibrated mu "
                             "recovers it within its uncertainty")
    parser.set_defaults(func=run)


def target_angles(values, chain_lengths) -> list:
    angles = []
    for value in values:
        try:
            angle = float(value)
        except ValueError:
            angle = math.nan
        if not 0 < angle < 90:
            raise UserError(f"--target-angle must be angles in degrees between 0 and 90 "
                            f"(exclusive), got {value!r}")
        angles.append(angle)
    if len(angles) != len(chain_lengths):
        raise UserError(f"--target-angle needs one angle per --chain-length: got "
                        f"{len(angles)} for {len(chain_lengths)}")
    return angles


def run(args, extra):
    check_replicas(args.replicas, least=2, why=" (a calibration needs a standard error)")
    targets = target_angles(args.target_angle, args.chain_length)
    if len(set(args.chain_length)) < len(args.chain_length):
        raise UserError("--chain-length lists a chain length twice")
    low, high = args.mu_range
    if not 0 <= low < high <= 10:
        raise UserError(f"--mu-range must satisfy 0 <= LOW < HIGH <= 10, got {low:g} {high:g}")
    if args.known_mu is not None and not low <= args.known_mu <= high:
        raise UserError(f"--known-mu must lie in the --mu-range [{low:g}, {high:g}], got "
                        f"{args.known_mu:g}")
    if args.max_evaluations < 2:
        raise UserError(f"--max-evaluations must be at least 2 (the range's ends), got "
                        f"{args.max_evaluations}")
    layout = study_layout(args)
    # every bad option fails here, before any run
    processors = study_processors(args, grid_cases(args, mu=low))
    out = args.out or REPO_ROOT / "runs" / (
        f"calibrate-{args.preset}-M{'-'.join(map(str, args.chain_length))}"
        f"-a{'-'.join(f'{t:g}' for t in targets)}")
    out.mkdir(parents=True, exist_ok=True)
    record_command(out, args.argv)
    runner = study_runner(args, layout, out, processors)
    # the bracket's two ends first, as one batch of heaps (one job array with --slurm)
    run_sweep(grid_cases(args, mu=round_mu(low)) + grid_cases(args, mu=round_mu(high)), out,
              replicas=args.replicas, runner=runner, allow_mixed=args.allow_mixed,
              processors=processors)

    def evaluate(mu):
        results = run_sweep(grid_cases(args, mu=mu), out, replicas=args.replicas,
                            runner=runner, allow_mixed=args.allow_mixed, processors=processors)
        write_results(results, out)
        failed = results[(results["row"] == "replica") & (results["regime"] == "failed")]
        if not failed.empty:
            first = failed.iloc[0]
            raise UserError(f"at mu = {mu:g}, {len(failed)} heap(s) failed (seed "
                            f"{int(first['seed'])}: {first['error']}; all in "
                            f"{out / 'results.csv'}): the calibration stops; the same command "
                            "continues it once the cause is fixed")
        aggregates = results[results["row"] == "aggregate"]
        return [estimate(aggregates[aggregates["chain_length"] == m].iloc[0])
                for m in args.chain_length]

    calibration = calibrate(evaluate, args.chain_length, targets, (low, high),
                            args.max_evaluations)
    calibration["replicas"] = args.replicas
    if args.known_mu is not None:
        calibration.update(round_trip(calibration, args.known_mu))
    write_text_atomic(out / "calibration.json", json.dumps(calibration, indent=2) + "\n")
    plot_calibration(calibration, out / "calibration.png")
    print(f"{calibration['status']}: {calibration['message']}")
    if calibration["mu"] is not None:
        uncertainty = calibration["mu_uncertainty"]
        print(f"mu = {calibration['mu']:.4g}"
              + (f" +- {uncertainty:.2g}" if uncertainty is not None else "")
              + f" after {calibration['n_evaluations']} values of mu, "
                f"{calibration['n_runs']} heap runs")
    if args.known_mu is not None:
        print(f"round trip: the targets were measured at mu = {args.known_mu:g}, which the "
              f"calibration {'recovers' if calibration['known_mu_recovered'] else 'misses'}"
              " within its uncertainty")
    print(f"results: {out / 'calibration.json'}, {out / 'calibration.png'}")
    return 0 if calibration["status"] in ("converged", "resolution") else 1


def round_trip(calibration: dict, known_mu: float) -> dict:
    """The known mu of a round trip and whether the calibrated mu is within its uncertainty of
    it (False when the calibration gave no mu or no uncertainty)."""
    mu, uncertainty = calibration["mu"], calibration["mu_uncertainty"]
    recovered = (mu is not None and uncertainty is not None
                 and abs(mu - known_mu) <= uncertainty)
    return {"known_mu": known_mu, "known_mu_recovered": recovered}


def estimate(row) -> Estimate:
    """The Estimate of one aggregate row of results.csv."""
    def number(value):
        return None if value is None or value != value else float(value)   # None, NaN: none
    return Estimate(chain_length=int(row["chain_length"]),
                    mean_deg=number(row["angle_of_repose_deg"]),
                    sem_deg=number(row["angle_sem_deg"]), n_piles=int(row["n_piles"]),
                    n_replicas=int(row["n_replicas"]))
