"""`flexchain bench`: throughput of flexchain, stock LIGGGHTS and LAMMPS on one packing."""
import shlex
import sys
import time
from pathlib import Path

from flexchain_tools.benchmark.bench import (CASE_PACKING, CASES, Bench, BenchOptions,
                                             format_report, missed_targets)
from flexchain_tools.benchmark.bench_packing import PackingRequest, packing
from flexchain_tools.core.errors import UserError
from flexchain_tools.running.liggghts import REPO_ROOT


def register(subparsers):
    parser = subparsers.add_parser(
        "bench", help="time flexchain, stock LIGGGHTS and LAMMPS side by side on one packing",
        description="Build (once, cached) a settled packing of chains in a box, then time every "
                    "case on it on each rank count, repeats round-robin. Prints a table of "
                    "medians and the ratios of docs/bench.md; writes bench.csv (medians), "
                    "runs.csv (every run) and, last, bench.json into --out. Exits with 1 "
                    "when a ratio falls short of its target (the results are written all "
                    "the same), with 0 when every target is met.")
    parser.add_argument("--beads", type=int, default=10000,
                        help="beads in the packing, rounded down to whole chains (default 10000)")
    parser.add_argument("--chain-length", "-M", type=int, default=24,
                        help="beads per chain of the packing (default 24)")
    parser.add_argument("--steps", type=int, default=2000,
                        help="timed steps per run (default 2000)")
    parser.add_argument("--warmup", type=int, default=200,
                        help="steps run before the timed ones in each run (default 200)")
    parser.add_argument("--repeats", type=int, default=3,
                        help="runs per case and rank count; the median is reported (default 3)")
    parser.add_argument("--np", type=int, nargs="+", default=[1, 2], dest="nprocs",
                        help="MPI rank counts (default: 1 2)")
    parser.add_argument("--cases", nargs="+", default=list(CASES), choices=CASES,
                        help=f"cases to run (default: all of {' '.join(CASES)})")
    parser.add_argument("--newton-bond", choices=("on", "off"), default="off",
                        help="newton setting for bonds and angles in the LIGGGHTS cases "
                             "(default off, as in the heap decks)")
    parser.add_argument("--seed", type=int, default=1, help="seed of the chain builder")
    parser.add_argument("--out", type=Path,
                        help="a new folder for the results (default runs/bench-<date>-<time>)")
    parser.set_defaults(func=run)


def run(args, extra):
    options = BenchOptions(steps=args.steps, warmup=args.warmup, repeats=args.repeats,
                           nprocs=tuple(args.nprocs), cases=tuple(args.cases),
                           newton_bond=args.newton_bond)
    options.validate()
    request = PackingRequest(beads=args.beads, chain_length=args.chain_length, seed=args.seed)
    request.validate()
    out = args.out or REPO_ROOT / "runs" / time.strftime("bench-%Y%m%d-%H%M%S")
    if (out / "bench.json").exists() or (out / "runs").exists():
        raise UserError(f"{out} already holds a benchmark; give a new --out (results are never "
                        f"overwritten)")
    out.mkdir(parents=True, exist_ok=True)

    def log(message):
        print(message, file=sys.stderr, flush=True)

    needed = {CASE_PACKING[case] for case in options.cases}
    packings = {}
    if "chains" in needed:
        packings["chains"] = packing(request, nprocs=max(options.nprocs), log=log)
    if "beads" in needed:
        # as many beads as the chains hold (whole chains), settled without links
        beads = request.chain_length * (request.beads // request.chain_length)
        packings["beads"] = packing(PackingRequest(beads=beads, chain_length=1, seed=args.seed),
                                    nprocs=max(options.nprocs), log=log)
    bench = Bench(packings, options, out, log=log)
    bench.run()
    report = bench.write("scripts/flexchain " + " ".join(map(shlex.quote, sys.argv[1:])))
    print(format_report(report))
    print(f"results: {out / 'bench.json'}, {out / 'bench.csv'}, {out / 'runs.csv'}")
    missed = missed_targets(report["ratios"])
    if missed:
        log(f"flexchain bench: {len(missed)} target(s) not met: "
            + "; ".join(f"{r['ratio']} {r['value']:.3f} < {r['target']:g}" for r in missed)
            + " (timings scatter on a loaded machine: rerun with nothing else running)")
        return 1
    return 0
