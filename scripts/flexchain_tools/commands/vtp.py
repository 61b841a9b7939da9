"""`flexchain vtp`: the chains of a run folder for ParaView (.vtp per dumped step, one .pvd)."""
from pathlib import Path


def register(subparsers):
    parser = subparsers.add_parser(
        "vtp", help="write the chains of a run as VTK PolyData for ParaView",
        description="For every dumped step of a heap run folder, write vtp/chains_<step>.vtp: "
                    "the beads as points (id, radius, velocity, mol, type) and the links as "
                    "lines (gap, tension, taut); and chains.pvd, which ParaView opens as one "
                    "animated dataset. `heap` writes them at the end of a run. See "
                    "docs/paraview.md.")
    parser.add_argument("run_dir", type=Path, metavar="RUN", help="a heap run folder")
    parser.add_argument("--out", type=Path, metavar="DIR",
                        help="folder for chains.pvd and vtp/ (default: the run folder)")
    parser.set_defaults(func=run)


def run(args, extra):
    from flexchain_tools.measure.paraview import write_run_paraview   # vtk only when it is needed
    pvd = write_run_paraview(args.run_dir, args.out)
    print(f"wrote {pvd} (open it in ParaView)")
    return 0
