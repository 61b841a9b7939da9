"""`flexchain sweep`: heaps over a grid of chain lengths and friction coefficients."""
from pathlib import Path

from flexchain_tools.commands.heap import add_case_options
from flexchain_tools.errors import UserError
from flexchain_tools.heap import PRESETS, HeapCase, with_stiffness
from flexchain_tools.liggghts import REPO_ROOT
from flexchain_tools.sweep import run_sweep, write_results


def register(subparsers):
    parser = subparsers.add_parser(
        "sweep", help="run heaps over a grid of M and mu, collect results.csv",
        description="Run `heap` for every chain length x friction coefficient. Resumable: "
                    "complete cases (with summary.json) are skipped, started ones resumed. "
                    "Writes results.csv and repose_vs_M.png into --out.")
    add_case_options(parser, many=True)
    parser.add_argument("--out", type=Path, default=REPO_ROOT / "runs" / "sweep",
                        help="sweep folder, one sub-folder per case (default runs/sweep)")
    parser.set_defaults(func=run)


def run(args, extra):
    if args.nprocs < 1:
        raise UserError(f"--np must be at least 1, got {args.nprocs}")
    preset = PRESETS[args.preset] if args.kn is None else with_stiffness(PRESETS[args.preset], args.kn)
    cases = [HeapCase(args.protocol, m, mu, preset, args.seed)
             for m in args.chain_length for mu in args.mu]
    for case in cases:
        case.validate()
    args.out.mkdir(parents=True, exist_ok=True)
    results = run_sweep(cases, args.out, nprocs=args.nprocs)
    write_results(results, args.out)
    print(results.to_string(index=False))
    print(f"results: {args.out / 'results.csv'}, {args.out / 'repose_vs_M.png'}")
    return 0 if results["status"].str.startswith("failed").sum() == 0 else 1
