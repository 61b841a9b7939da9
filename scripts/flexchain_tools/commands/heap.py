"""`flexchain heap`: build chains, form a heap, print its angle of repose."""
import json
from pathlib import Path

from flexchain_tools.heap import (INPUTS, PRESETS, PROTOCOLS, HeapCase, create_run_folder,
                                  run_heap, with_stiffness)
from flexchain_tools.errors import UserError
from flexchain_tools.liggghts import LIGGGHTS_BINARY, REPO_ROOT


def add_case_options(parser, many=False):
    """The options that define a case; with many=True, --chain-length and --mu take lists."""
    nargs = "+" if many else None
    parser.add_argument("--chain-length", "-M", type=int, nargs=nargs, default=[12] if many else 12,
                        help="beads per chain M (default 12)")
    parser.add_argument("--mu", type=float, nargs=nargs, default=[0.3] if many else 0.3,
                        help="friction coefficient mu_s = mu_r of beads and walls (default 0.3)")
    parser.add_argument("--protocol", choices=PROTOCOLS, default="lift",
                        help="lift: settle in a tube and lift it (default); "
                             "pour: from a hopper onto a disk")
    parser.add_argument("--preset", choices=sorted(PRESETS), default="default",
                        help="quick (about a minute), default (a few thousand beads, minutes), "
                             "paper (the seed's stiffness, for a cluster); see docs/heaps.md")
    parser.add_argument("--kn", type=float, metavar="N_PER_M",
                        help="contact stiffness k_n = k_s (and the links' k_nt2, k_c) instead of "
                             "the preset's; the time step follows as 0.2*sqrt(m/(2 k_n))")
    parser.add_argument("--seed", type=int, default=1, help="seed of the chain builder")
    parser.add_argument("--np", type=int, default=2, dest="nprocs",
                        help="MPI ranks (default 2)")


def register(subparsers):
    parser = subparsers.add_parser(
        "heap", help="build chains, form a heap and measure its angle of repose",
        description="Build chains, run inputs/in.heap_<protocol> under mpirun, measure the angle "
                    "of repose of the heap at rest and write summary.json in the run folder.")
    add_case_options(parser)
    parser.add_argument("--out", type=Path,
                        help="run folder (default runs/heap-<protocol>-M<M>-mu<mu>-<preset>[-kn<kn>])")
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--force", action="store_true", help="replace an existing run folder")
    mode.add_argument("--resume", action="store_true",
                      help="continue the run in --out from its last restart")
    parser.add_argument("--prepare-only", action="store_true",
                        help="only build the run folder (chains, meshes, deck.vars) and print "
                             "the mpirun line that runs it, e.g. for a batch script of your own")
    parser.set_defaults(func=run)


def default_out(case) -> Path:
    name = f"heap-{case.protocol}-M{case.chain_length}-mu{case.mu:g}-{case.preset.name}"
    if case.preset != PRESETS[case.preset.name]:
        name += f"-kn{case.preset.kn:g}"
    return REPO_ROOT / "runs" / name


def run(args, extra):
    if args.nprocs < 1:
        raise UserError(f"--np must be at least 1, got {args.nprocs}")
    preset = PRESETS[args.preset] if args.kn is None else with_stiffness(PRESETS[args.preset], args.kn)
    case = HeapCase(args.protocol, args.chain_length, args.mu, preset, args.seed)
    out = args.out or default_out(case)
    if args.prepare_only:
        create_run_folder(case, out, force=args.force)
        print(f"prepared {out}; run it with:")
        print(f"  cd {out} && mpirun -np {args.nprocs} {LIGGGHTS_BINARY} "
              f"-in {INPUTS / f'in.heap_{args.protocol}'} $(cat deck.vars)")
        print(f"then measure: scripts/flexchain repose {out / 'final.dump'}")
        return 0
    summary = run_heap(case, out, nprocs=args.nprocs, force=args.force, resume=args.resume)
    outputs = summary["outputs"]
    if outputs.get("status") == "no heap":
        print(f"no heap: {outputs.get('reason', '')} ({out})")
    else:
        print(f"angle of repose {outputs['angle_of_repose_deg']:.1f} +- "
              f"{outputs['angle_std_deg']:.1f} deg, height {1e3 * outputs['height_m']:.1f} mm, "
              f"base radius {1e3 * outputs['base_radius_m']:.1f} mm, {outputs['n_beads']} beads")
    print(json.dumps(outputs, indent=2))
    timings = summary["timings"]
    print(f"LIGGGHTS: {timings['steps']} steps in {timings['liggghts_s']:.0f} s on "
          f"{args.nprocs} rank(s), {timings['bead_steps_per_s']:.3g} bead-steps/s")
    print(f"run folder: {out}")
    return 0
