"""`flexchain decompose`: how the beads of a snapshot fall onto processors grids."""
from pathlib import Path

import pandas as pd

from flexchain_tools.core.errors import UserError
from flexchain_tools.measure.decomposition import Grid, best_grid, grid_summary
from flexchain_tools.measure.data_file import is_data_file, read_data_snapshot
from flexchain_tools.measure.dump import read_snapshot

# The grids and rank counts that docs/cluster.md compares.
DEFAULT_GRIDS = ("2x2x1", "4x4x1", "1x1x16", "2x2x16", "1x1x64")
DEFAULT_RANKS = (16, 64, 256)
# The ghost cutoff of the heap decks: two links of 2 mm beads with l0 = 1 mm and a skin of
# 0.5 mm (bond_style chain/link raises it to this when angles exist and newton_bond is off).
GHOST_CUTOFF = 0.0115


def register(subparsers):
    parser = subparsers.add_parser(
        "decompose", help="each rank's beads and ghosts on processors grids, for a snapshot",
        description="Read a snapshot of a text dump (the last by default), or the beads of a "
                    "data file (chains.data: the loose fill before the run), and print, for each "
                    "processors grid, the busiest rank's beads over the mean (1 is an even "
                    "split), its ghosts and the ranks left without a bead; then, for each rank "
                    "count, the grid n x n x m whose busiest rank holds the fewest beads. "
                    "LIGGGHTS 3.8 splits the box into equal bricks (no balance command). See "
                    "docs/cluster.md.")
    parser.add_argument("dump", type=Path, help="a text dump (final.dump, dump/heap.<step>.dump) "
                                                "or a data file (chains.data)")
    parser.add_argument("--step", type=int, help="the snapshot's step (default: the last)")
    parser.add_argument("--grid", nargs="+", default=list(DEFAULT_GRIDS), metavar="PXxPYxPZ",
                        help=f"grids to show (default {' '.join(DEFAULT_GRIDS)})")
    parser.add_argument("--ranks", nargs="+", type=int, default=list(DEFAULT_RANKS),
                        help=f"rank counts to find the best grid for (default "
                             f"{' '.join(map(str, DEFAULT_RANKS))})")
    parser.add_argument("--ghost-cutoff", type=float, default=GHOST_CUTOFF, metavar="M",
                        help=f"the ghost cutoff in m (default {GHOST_CUTOFF}, the heap decks')")
    parser.add_argument("--shrink-z", action="store_true",
                        help="split the beads' extent in z instead of the snapshot's box, as "
                             "LIGGGHTS does for a lift whose grid splits z (its box is "
                             "shrink-wrapped in z, docs/cluster.md); for a data file or a dump of "
                             "a run that kept the data file's box")
    parser.set_defaults(func=run)


def run(args, extra):
    if not args.ghost_cutoff >= 0:
        raise UserError(f"--ghost-cutoff must be >= 0 m, got {args.ghost_cutoff}")
    if any(n < 1 for n in args.ranks):
        raise UserError(f"--ranks must be at least 1, got {args.ranks}")
    try:
        grids = [Grid.parse(text) for text in args.grid]
    except ValueError as error:
        raise UserError(f"--grid: {error}") from None
    if is_data_file(args.dump):
        if args.step is not None:
            raise UserError(f"--step: {args.dump} is a data file, which holds one state")
        snapshot = read_data_snapshot(args.dump)
    else:
        snapshot = read_snapshot(args.dump, args.step)
    positions = snapshot.atoms[["x", "y", "z"]].to_numpy()
    if args.shrink_z:
        snapshot.box[2] = positions[:, 2].min(), positions[:, 2].max()
    print(f"{args.dump}, step {snapshot.step}: {len(positions)} beads, ghost cutoff "
          f"{args.ghost_cutoff:g} m")
    table = pd.DataFrame([grid_summary(positions, snapshot.box, g, args.ghost_cutoff)
                          for g in grids])
    print(table.to_string(index=False, float_format=lambda v: f"{v:.2f}"))
    best = []
    for ranks in args.ranks:
        try:
            best.append(best_grid(positions, snapshot.box, ranks, args.ghost_cutoff))
        except ValueError as error:
            print(f"{ranks} ranks: {error}")
    if best:
        print("best grid per rank count:")
        print(pd.DataFrame(best).to_string(index=False, float_format=lambda v: f"{v:.2f}"))
    return 0
