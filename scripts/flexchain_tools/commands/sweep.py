"""`flexchain sweep`: heaps with replicas over a grid of chain lengths, friction coefficients,
bead counts, lift speeds, stiffnesses and aspect ratios."""
import itertools
import sys
from pathlib import Path

from flexchain_tools.commands.heap import (GRID_OPTIONS, add_case_options,
                                           add_processors_option, case_from_args,
                                           check_replicas, print_how_to_run)
from flexchain_tools.core.errors import UserError
from flexchain_tools.model.heap_case import case_name
from flexchain_tools.running.heap import create_run_folder
from flexchain_tools.running.heap_runners import LocalRunner
from flexchain_tools.running.layout import Layout, choose_layout
from flexchain_tools.running.liggghts import REPO_ROOT
from flexchain_tools.running.processors import parse_processors, processors_options
from flexchain_tools.running.run_lock import RunLock
from flexchain_tools.running.slurm_array import SlurmRunner, require_sbatch
from flexchain_tools.studies.replicas import replica_dir
from flexchain_tools.studies.study import record_command
from flexchain_tools.studies.sweep import case_dir, run_sweep, write_results


def add_sweep_options(parser, default_out, replicas=3, least=1, lists=GRID_OPTIONS, without=()):
    """The options of a sweep-based study: the case options (those in `lists` take lists),
    --replicas, --out."""
    add_case_options(parser, lists=lists, without=(*without, "nprocs"))
    parser.add_argument("--np", type=int, dest="nprocs",
                        help="MPI ranks per heap (default: the layout that heaps-per-hour "
                             "measured here, else 2; with --jobs only, the cores / J)")
    parser.add_argument("--jobs", type=int, metavar="J",
                        help="heaps at once on this machine, each on --np ranks, J x np at "
                             "most the cores (default: the layout that heaps-per-hour measured "
                             "here, else 1; with --np only, the cores / np)")
    parser.add_argument("--slurm", action="store_true",
                        help="run the missing heaps as one SLURM job array of "
                             "inputs/slurm/heap.sbatch (--np ranks each) and return; the same "
                             "command again collects the results once the tasks are done "
                             "(docs/slurm.md)")
    add_processors_option(parser, each=" of every heap")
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


def study_layout(args) -> Layout:
    """The layout of the study's heaps from --jobs, --np and --slurm (layout.choose_layout);
    sets args.nprocs. Bad values fail here, before any run."""
    if args.slurm:
        require_sbatch()
    layout = choose_layout(args.jobs, args.nprocs, args.slurm)
    args.nprocs = layout.nprocs
    return layout


def study_processors(args, cases) -> dict:
    """The processor grids of --processors for every heap of the study (parse_processors, on
    the cases' protocol and the layout's ranks: call study_layout first)."""
    return parse_processors(args.processors, cases[0].protocol, args.nprocs)


def study_runner(args, layout: Layout, out, processors=None):
    """The runner of the study's heaps: a SLURM job array (its tasks on the `processors`
    grids), or `layout` on this machine (said in one line)."""
    if args.slurm:
        return SlurmRunner(out, layout.nprocs, options=processors_options(processors or {}))
    print(f"flexchain: {layout.note}", file=sys.stderr)
    return LocalRunner(layout.jobs, layout.nprocs)


def grid_cases(args, **fixed) -> list:
    """The product of the list options' values, as validated cases (an option not given takes
    the preset's value; `fixed` sets options the command left out)."""
    lists = {name: [fixed[name]] if name in fixed else _as_list(getattr(args, name, None))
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
    parser.add_argument("--prepare-only", action="store_true",
                        help="build the chains, walls and deck variables of each case's first "
                             "replica (seed --seed) in its folder, print how to run them, and "
                             "stop: no heap runs, no results.csv")
    parser.set_defaults(func=run)


def prepare_cases(cases, out: Path, nprocs: int, processors=None):
    """The --prepare-only of a sweep: each case's first replica folder, as heap --prepare-only
    makes it (its mpirun line on the `processors` grids); a folder that exists is left as it
    is."""
    for case in cases:
        folder = replica_dir(case_dir(out, case), case.seed)
        if folder.exists():
            print(f"kept {folder}: it exists")
            continue
        with RunLock(folder):
            create_run_folder(case, folder)
        print_how_to_run(folder, case.protocol, nprocs, processors)


def write_as_cases_complete(out: Path, cases, also=None):
    """The on_cases_complete of a study command (sweep.run_sweep): results.csv and its plots,
    and then also(results), written again with the cases complete so far, so that the rows of
    a long study can be committed as its cases complete; the cases still running are absent."""
    def write(table):
        results = write_results(table, out)
        if also:
            also(results)
        done = int((table["row"] == "aggregate").sum())
        print(f"flexchain: {done} of {len(cases)} cases complete, in {out / 'results.csv'}",
              file=sys.stderr, flush=True)
    return write


def run(args, extra):
    check_replicas(args.replicas)
    layout = study_layout(args)
    cases = grid_cases(args)
    processors = study_processors(args, cases)
    if args.prepare_only:
        prepare_cases(cases, args.out, layout.nprocs, processors)
        return 0
    args.out.mkdir(parents=True, exist_ok=True)
    record_command(args.out, args.argv)
    results = run_sweep(cases, args.out, replicas=args.replicas,
                        runner=study_runner(args, layout, args.out, processors),
                        allow_mixed=args.allow_mixed, processors=processors,
                        on_cases_complete=write_as_cases_complete(args.out, cases))
    write_results(results, args.out)
    shown = results[["chain_length", "mu", "n_beads", "aspect_ratio", "row", "seed", "regime",
                     "angle_of_repose_deg", "angle_sem_deg", "height_ratio"]]
    print(shown.to_string(index=False))
    print(f"results: {args.out / 'results.csv'}, {args.out / 'repose_vs_M.png'}")
    return 0 if (results["regime"] == "failed").sum() == 0 else 1
