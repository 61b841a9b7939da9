"""`flexchain heap`: build chains, form a heap, print its regime and angle of repose."""
import argparse
import json
from pathlib import Path

from flexchain_tools.core.checkout import INPUTS
from flexchain_tools.core.errors import UserError
from flexchain_tools.measure.overlap import describe_overlaps
from flexchain_tools.measure.repose import PILE
from flexchain_tools.model.calibrated import calibrated_case, describe_calibration
from flexchain_tools.model.heap_case import (BASES, DEFAULT_PROTOCOL, FUNNEL_MOUTH_DIAMETER,
                                             FUNNEL_TIP_GAP, PROTOCOLS, case_name,
                                             container_radius, make_case)
from flexchain_tools.model.presets import PRESETS
from flexchain_tools.running.heap import create_run_folder, run_heap
from flexchain_tools.running.liggghts import LIGGGHTS_BINARY, REPO_ROOT, mpirun_prefix
from flexchain_tools.running.processors import (deck_variables, parse_processors,
                                                processors_options)
from flexchain_tools.running.run_lock import RunLock
from flexchain_tools.running.slurm_array import SlurmRunner, require_sbatch
from flexchain_tools.studies.replicas import run_replicas

# The options of a case that a sweep takes as lists (its grid is their product), with the
# HeapCase override each one sets.
GRID_OPTIONS = ("chain_length", "mu", "beads", "lift_speed", "kn", "aspect_ratio",
                "tube_diameter", "feed_beads")
# A tube diameter below this many mm is taken for one given in metres by mistake.
SMALLEST_TUBE_MM = 1.0
# The options that only one method takes (argparse dest: flag): heap's calibrated default
# refuses those of the other method.
METHOD_ONLY_OPTIONS = {"lift": {"aspect_ratio": "--aspect-ratio",
                                "tube_diameter": "--tube-diameter",
                                "lift_speed": "--lift-speed"},
                       "funnel": {"feed_beads": "--feed-beads"}}
# The mu of the commands other than heap (the studies): a study names the mu it runs at, and
# those of docs/validation that leave it out ran at this one.
STUDY_MU = 0.3


def add_case_options(parser, lists=(), without=(), calibrated=False):
    """The options that define a case; those named in `lists` (of GRID_OPTIONS) take lists,
    those in `without` are left out (the command sets them). With `calibrated`, --mu and
    --protocol default to the chain length's calibration (with_calibrated_defaults)."""
    def option(name, *flags, default=None, **kwargs):
        if name in without:
            return
        many = name in lists
        if many and default is not None:
            default = [default]
        parser.add_argument(*flags, nargs="+" if many else None, default=default, **kwargs)

    option("chain_length", "--chain-length", "-M", type=int, default=12,
           help="beads per chain M (default 12)")
    if calibrated:
        option("mu", "--mu", type=float,
               help=f"friction coefficient mu_s = mu_r of beads and walls (default: the "
                    f"calibrated mu of the chain length's group, {calibrated_case(1).mu:g} "
                    f"for single beads, {calibrated_case(2).mu:g} for chains; "
                    f"docs/validation.md)")
    else:
        option("mu", "--mu", type=float, default=STUDY_MU,
               help=f"friction coefficient mu_s = mu_r of beads and walls (default "
                    f"{STUDY_MU:g})")
    if "protocol" not in without:
        parser.add_argument("--protocol", choices=PROTOCOLS,
                            help=f"pour: from a hopper through a wide funnel onto a finite "
                                 f"disk with a rough layer of fixed beads (ours); lift: settle "
                                 f"in a tube on a plate and lift the tube; funnel: the lab's "
                                 f"funnel, a {1e3 * FUNNEL_MOUTH_DIAMETER:g} mm mouth that rises "
                                 f"with the heap, {1e2 * FUNNEL_TIP_GAP:g} cm above its top, onto "
                                 f"a plate (the lift and the funnel are the model's source's "
                                 f"protocols; default {DEFAULT_PROTOCOL}, or the preset's: "
                                 f"lab-full is a lift"
                                 + (f"; with the default preset and no --base, the lab "
                                    f"case that the chain length's mu was calibrated on: "
                                    f"{describe_calibration(calibrated_case(1))}; "
                                    f"{describe_calibration(calibrated_case(2))}"
                                    if calibrated else "")
                                 + "); see docs/heaps.md")
    parser.add_argument("--preset", choices=sorted(PRESETS), default="default",
                        help="quick (720 beads at 1e5 N/m), default (1e4 N/m; heap without "
                             "--protocol: the lab case the chain length's mu was calibrated "
                             "on; the pour: 4,800 beads, 9,600 at M = 12), paper (40,000 "
                             "beads at the model's 1e6 N/m, for a cluster), lab-full (the "
                             "lab's experiment: a lift of 34,000 beads in its 16 mm cylinder "
                             "at 1 mm/s, for a cluster, docs/cluster.md); see docs/heaps.md")
    option("beads", "--beads", type=int, metavar="N",
           help="number of beads instead of the preset's: a whole number of chains, a "
                "multiple of M")
    option("aspect_ratio", "--aspect-ratio", type=float, metavar="H/D",
           help="lift only: aspect ratio H/D of the settled column instead of the preset's "
                "for this M; the tube radius follows from the beads and the settled packing "
                "(docs/heaps.md)")
    option("tube_diameter", "--tube-diameter", type=float, metavar="D_MM",
           help="lift: the tube's inner diameter in mm (the model's source: 16, 22, 60, 104); "
                "then the beads follow from --aspect-ratio (default the preset's), or the H/D "
                "from --beads; not both")
    if "base" not in without:
        parser.add_argument("--base", choices=BASES,
                            help="pour only: the base the heap forms on: rough (a fixed layer "
                                 "of beads on the disk, the default) or flat (the bare disk, wall "
                                 "friction only); see docs/heaps.md")
    option("feed_beads", "--feed-beads", type=int, metavar="N",
           help="funnel only: pour the beads into the funnel in portions of N (whole chains), "
                "the next once fewer than N/2 of those poured are left above its tip; the "
                "portions wait above the hopper (default: the whole fill at the start; "
                "docs/heaps.md, \"The fed funnel\")")
    option("lift_speed", "--lift-speed", type=float, metavar="V",
           help="lift only: speed of the tube (m/s) instead of the preset's")
    option("kn", "--kn", type=float, metavar="N_PER_M",
           help="contact stiffness k_n = k_s (and the links' k_nt2, k_c) instead of the "
                "preset's; the time step follows as 0.2*sqrt(m/(2 k_n))")
    parser.add_argument("--seed", type=int, default=1,
                        help="seed of the chain builder (default 1); replica k of --replicas "
                             "uses seed + k - 1")
    if "nprocs" not in without:
        parser.add_argument("--np", type=int, default=2, dest="nprocs",
                            help="MPI ranks (default 2)")


def case_from_args(args, **grid):
    """The case that args define, with `grid` (GRID_OPTIONS names) replacing their values."""
    values = {name: grid[name] if name in grid else getattr(args, name, None)
              for name in GRID_OPTIONS}
    return make_case(args.protocol, values["chain_length"], values["mu"], args.preset,
                     seed=args.seed, beads=values["beads"], lift_speed=values["lift_speed"],
                     kn=values["kn"], aspect_ratio=values["aspect_ratio"],
                     base=getattr(args, "base", None),
                     tube_diameter=metres_of_tube(values["tube_diameter"]),
                     feed_beads=values["feed_beads"])


def with_calibrated_defaults(args):
    """heap's args with the calibration of the chain length's group filled in: its mu unless
    --mu is given; on the default preset with neither --protocol nor --base, the lab case it was
    calibrated on, each part unless given: for a lift the tube, H/D and lift speed (with both
    --beads and --aspect-ratio the tube follows from them, so the calibration's is not set), for
    the funnel the fill and its portions in whole chains."""
    values = vars(args).copy()
    lab = calibrated_case(args.chain_length)
    if values["mu"] is None:
        values["mu"] = lab.mu
    if args.preset != "default" or args.protocol is not None or args.base is not None:
        return argparse.Namespace(**values)
    values["protocol"] = lab.protocol
    for protocol, options in METHOD_ONLY_OPTIONS.items():
        given = [flag for name, flag in options.items() if values[name] is not None]
        if given and protocol != lab.protocol:
            raise UserError(f"{lab.group} default to the {lab.protocol} of their "
                            f"calibration ({describe_calibration(lab)}), which takes no "
                            f"{given[0]}; give --protocol {protocol} for it")
    if lab.protocol == "lift":
        if values["lift_speed"] is None:
            values["lift_speed"] = lab.lift_speed
        if values["tube_diameter"] is None and None in (args.beads, args.aspect_ratio):
            values["tube_diameter"] = 1e3 * lab.tube_diameter
        if values["aspect_ratio"] is None and values["beads"] is None:
            values["aspect_ratio"] = lab.aspect_ratio
    else:
        if values["beads"] is None:
            values["beads"] = lab.beads_for(args.chain_length)
        if values["feed_beads"] is None:
            values["feed_beads"] = lab.feed_beads_for(args.chain_length, values["beads"])
    return argparse.Namespace(**values)


def metres_of_tube(millimetres):
    """--tube-diameter (mm) in metres; a value that looks like metres is refused with a hint."""
    if millimetres is None:
        return None
    if not millimetres >= SMALLEST_TUBE_MM:
        hint = (f": {millimetres:g} looks like metres; for a {1e3 * millimetres:g} mm tube give "
                f"--tube-diameter {1e3 * millimetres:g}" if 0 < millimetres < 1 else "")
        raise UserError(f"--tube-diameter is the tube's inner diameter in mm, got "
                        f"{millimetres:g}{hint}")
    return millimetres / 1e3


def check_replicas(replicas, least=1, why=""):
    if not (isinstance(replicas, int) and replicas >= least):
        raise UserError(f"--replicas must be an integer >= {least}{why}, got {replicas}")


def register(subparsers):
    parser = subparsers.add_parser(
        "heap", help="build chains, form a heap, measure its regime and angle of repose",
        description="Build chains, run inputs/in.heap_<protocol> under mpirun, classify the heap "
                    "at rest (pile, partial, column, layer or edge), measure the angle of repose "
                    "of a pile and write summary.json in the run folder.")
    add_case_options(parser, calibrated=True)
    parser.add_argument("--replicas", type=int, default=1, metavar="K",
                        help="run K chain seeds (seed, seed + 1, ...), each in a sub-folder "
                             "seed<S>; summary.json then holds every replica and the mean, "
                             "standard deviation and standard error of the angle over the "
                             "piles (default 1)")
    parser.add_argument("--out", type=Path,
                        help="run folder (default runs/heap-<protocol>-M<M>-mu<mu>-<preset>, "
                             "followed by every option that differs from the preset)")
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--force", action="store_true", help="replace an existing run folder")
    mode.add_argument("--resume", action="store_true",
                      help="continue the run in --out from its last restart (with --replicas: "
                           "skip the complete replicas, continue the started ones)")
    parser.add_argument("--allow-mixed", action="store_true",
                        help="with --resume: continue a folder that another code version "
                             "prepared (case.json's code; see docs/heaps.md, \"Provenance\"); "
                             "its summary's code is then \"mixed\"")
    parser.add_argument("--prepare-only", action="store_true",
                        help="only build the run folder (chains, meshes, deck.vars) and print "
                             "the mpirun line that runs it, e.g. for a batch script of your own")
    add_processors_option(parser)
    parser.add_argument("--slurm", action="store_true",
                        help="run the heap (its --replicas) as a SLURM job array of "
                             "inputs/slurm/heap.sbatch on --np ranks each, in <out>/seed<S>, and "
                             "return; the same command again collects the result once the jobs "
                             "are done (docs/slurm.md)")
    parser.set_defaults(func=run)


def add_processors_option(parser, each=""):
    """--processors, of `heap` and (with `each`, saying that every heap takes it) the studies."""
    parser.add_argument("--processors", nargs="+", metavar="[PHASE=]PXxPYxPZ",
                        help=f"LIGGGHTS's processor grid{each}, px x py x pz bricks, one per "
                             "rank (default: LIGGGHTS chooses px x py x 1); for the lift also "
                             "per phase, e.g. settle=1x1x16 lift=2x2x4 rest=4x4x1: a phase "
                             "with a grid of its own starts again from the restart of the "
                             "phase before on it (docs/cluster.md)")


def default_out(case, replicas=1) -> Path:
    return REPO_ROOT / "runs" / f"heap-{case_name(case, replicas)}"


def run(args, extra):
    if args.nprocs < 1:
        raise UserError(f"--np must be at least 1, got {args.nprocs}")
    check_replicas(args.replicas)
    case = case_from_args(with_calibrated_defaults(args))
    print(describe_case(case, args.nprocs))
    processors = parse_processors(args.processors, case.protocol, args.nprocs)
    out = args.out or default_out(case, args.replicas)
    if args.prepare_only:
        if args.replicas != 1 or args.slurm:
            raise UserError("--prepare-only prepares one run folder: leave out --replicas "
                            "and --slurm")
        with RunLock(out):
            create_run_folder(case, out, force=args.force)
        print_how_to_run(out, case.protocol, args.nprocs, processors)
        return 0
    if args.slurm:
        if args.force:
            raise UserError("--slurm with --force would replace the run folder at every call, "
                            "the one that collects the results too: remove the folder instead")
        require_sbatch()
        summary = run_replicas(case, out, args.replicas, nprocs=args.nprocs, resume=True,
                               allow_mixed=args.allow_mixed,
                               runner=SlurmRunner(out, args.nprocs,
                                                  options=processors_options(processors)),
                               processors=processors)
        print_replicas(summary)
    elif args.replicas == 1:
        summary = run_heap(case, out, nprocs=args.nprocs, force=args.force, resume=args.resume,
                           allow_mixed=args.allow_mixed, processors=processors)
        print_outputs(summary["outputs"])
        print(describe_overlaps(summary["outputs"]))
        print(json.dumps(summary["outputs"], indent=2))
        timings = summary["timings"]
        print(f"LIGGGHTS: {timings['steps']} steps in {timings['liggghts_s']:.0f} s on "
              f"{args.nprocs} rank(s), {timings['bead_steps_per_s']:.3g} bead-steps/s")
    else:
        summary = run_replicas(case, out, args.replicas, nprocs=args.nprocs, force=args.force,
                               resume=args.resume, allow_mixed=args.allow_mixed,
                               processors=processors)
        print_replicas(summary)
    if summary.get("failed"):
        print(f"failed replicas: {summary['failed']}")
        return 1
    print(f"run folder: {out}")
    return 0


def print_replicas(summary):
    for record in summary["replicas"]:
        print(f"seed {record['seed']}: ", end="")
        print_outputs(record)
    print_aggregate(summary["aggregate"])


def describe_case(case, nprocs) -> str:
    """The case as the lab would name it: method and its container, H/D, beads and mass, chain
    length, mu and whether it is the calibrated one."""
    if case.protocol == "lift":
        method = (f"cylinder lift, D = {2e3 * container_radius(case):.1f} mm, aiming at H/D "
                  f"{case.aspect_ratio:.3g}, lifted at {1e3 * case.preset.lift_speed:g} mm/s")
    elif case.protocol == "funnel":
        method = (f"the lab's funnel, a {1e3 * FUNNEL_MOUTH_DIAMETER:g} mm mouth "
                  f"{1e2 * FUNNEL_TIP_GAP:g} cm above the heap"
                  + (f", fed {case.feed_beads} beads at a time" if case.feed_beads else ""))
    else:
        method = f"pour (ours) through a wide funnel onto a {case.base} disk"
    lab = calibrated_case(case.chain_length)
    if case.mu != lab.mu:
        status = f"not the calibrated {lab.mu:g} of {lab.group}"
    elif case.chain_length == lab.chain_length:
        status = (f"calibrated for {lab.group} to the lab's {lab.target_angle_deg:g} deg, "
                  f"docs/validation/{lab.study}")
    else:
        status = (f"the {lab.group}' mu, calibrated on M = {lab.chain_length} to the lab's "
                  f"{lab.target_angle_deg:g} deg, docs/validation/{lab.study}")
    stiffness = _power_of_ten(case.preset.kn)
    return (f"case: {method}; {case.n_beads} beads ({1e3 * case.bead_mass:.1f} g) of M = "
            f"{case.chain_length}; mu = {case.mu:g} ({status}); k_n = {stiffness} N/m; "
            f"seed {case.seed}; {nprocs} rank(s)")


def _power_of_ten(value) -> str:
    """1e4 for 10000.0, as the docs write stiffnesses; other values as %g."""
    mantissa, exponent = f"{value:e}".split("e")
    return f"1e{int(exponent)}" if float(mantissa) == 1 else f"{value:g}"


def print_how_to_run(folder, protocol, nprocs, processors=None):
    """What --prepare-only prints: the folder, the line that runs its deck (on the processor
    grids, if given), the measurement."""
    launcher = " ".join(mpirun_prefix(nprocs) + [str(LIGGGHTS_BINARY)])
    grids = "".join(f" -var {name} {value}"
                    for name, value in deck_variables(processors or {}, protocol).items())
    print(f"prepared {folder}; run it with:")
    print(f"  cd {folder} && {launcher} -in {INPUTS / f'in.heap_{protocol}'} $(cat deck.vars)"
          f"{grids}")
    print(f"then measure: scripts/flexchain repose {folder / 'final.dump'}")


def print_outputs(outputs):
    """One line: the regime and, for a pile, its angle; plainly not an angle otherwise; for a
    lift, the tube, the settled H/D and the mass. For the funnel, a line before it says whether
    the funnel emptied."""
    if outputs.get("funnel_state"):
        print_funnel(outputs)
    ratio = outputs.get("height_ratio")
    height = f", height ratio {ratio:.2f}" if ratio is not None else ""
    if outputs.get("tube_diameter_m") is not None:
        height += (f"; lift from a tube of D = {1e3 * outputs['tube_diameter_m']:.1f} mm, "
                   f"settled H/D {outputs['settled_aspect_ratio']:.2f}, "
                   f"{outputs['mass_g']:.1f} g")
    lost = outputs.get("n_beads_lost")
    base = "" if lost is None else (
        f"; footprint out to {1e3 * outputs['footprint_reach_m']:.1f} mm on a base of "
        f"{1e3 * outputs['disk_radius_m']:.1f} mm, {lost} beads lost over its edge")
    if outputs["regime"] == PILE:
        print(f"pile: angle of repose {outputs['angle_of_repose_deg']:.1f} +- "
              f"{outputs['angle_std_deg']:.1f} deg over the sectors, height "
              f"{1e3 * outputs['height_m']:.1f} mm, cone base radius "
              f"{1e3 * outputs['base_radius_m']:.1f} mm{height}, plateau ratio "
              f"{outputs['plateau_ratio']:.2f}{base}")
        return
    slope = outputs.get("flank_slope_deg")
    slope = f"; flank slope {slope:.1f} deg, NOT an angle of repose" if slope is not None else ""
    print(f"{outputs['regime']}: not a pile, no angle of repose ({outputs['regime_reason']})"
          f"{slope}{height}{base}")


def print_funnel(outputs):
    """The funnel's end (a run's outputs or a replica's record)."""
    state, left = outputs["funnel_state"], outputs["n_beads_in_funnel"]
    where = (f"at t = {outputs['funnel_end_time_s']:.3f} s, its tip risen by "
             f"{1e3 * outputs['funnel_risen_m']:.1f} mm")
    if state == "empty":
        print(f"funnel: empty {where}")
    elif state == "jammed":
        waiting = outputs.get("n_beads_not_poured") or 0
        unpoured = f" ({waiting} of them in portions never poured)" if waiting else ""
        print(f"funnel: JAMMED {where}: an arch holds {left} beads at rest in the hopper and "
              f"funnel{unpoured}; the heap below is measured without them")
    else:
        print(f"funnel: NOT EMPTY at the time limit {where}: {left} beads still in the hopper "
              f"and funnel; the heap below is measured without them")


def print_aggregate(aggregate):
    counts = ", ".join(f"{n} {regime}" for regime, n in aggregate["regime_counts"].items() if n)
    print(f"regime over {aggregate['n_complete']} replicas: {aggregate['regime']} ({counts})")
    if aggregate["angle_sem_deg"] is not None:
        print(f"angle of repose over {aggregate['n_piles']} pile replicas: "
              f"{aggregate['angle_mean_deg']:.2f} +- {aggregate['angle_sem_deg']:.2f} deg "
              f"(standard error; standard deviation {aggregate['angle_std_deg']:.2f} deg)")
    else:
        print(f"angle of repose: {aggregate['uncertainty_note']}")
