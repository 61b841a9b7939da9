"""`flexchain repose`: the angle of repose of the heap in a LIGGGHTS text dump."""
import argparse
import json
from pathlib import Path

from flexchain_tools.core.errors import UserError
from flexchain_tools.measure.repose import HeapCriteria
from flexchain_tools.measure.repose_report import analyse_dump

DESCRIPTION = """\
Measure the heap in one snapshot of a LIGGGHTS text dump (dump custom with at least id x y z;
radius and mol are used when present). The free surface is found in azimuthal sectors around
the heap axis, a line is fitted to each sector's flank between the top cap and the toe, and the
flank slope is the mean +- standard deviation over the sectors. The shape's regime is pile,
partial (a slumped column or frustum), column (standing), layer or edge (held by the edge of a
finite base, --disk-radius); only a pile's flank slope is an angle of repose (see
docs/repose.md). Prints JSON on stdout: regime, regime_reason, angle_of_repose_deg and
angle_std_deg (null unless a pile), flank_slope_deg, plateau_ratio, height_ratio (with
--settled-height), height_m, base_radius_m (the fitted cone's), footprint_radius_m,
disk_radius_m, n_beads_lost (with --lost-below), n_beads, ...
Writes profile.csv (the surface per sector and radial bin), heap.png (side view coloured by chain,
with the fitted flanks) and repose.json into the dump's folder, or into --out.
"""


def register(subparsers):
    defaults = HeapCriteria()
    parser = subparsers.add_parser(
        "repose", help="measure the angle of repose in a LIGGGHTS text dump",
        description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("dump", type=Path, help="LIGGGHTS text dump (dump custom)")
    parser.add_argument("--step", type=int, help="time step of the snapshot (default: the last)")
    parser.add_argument("--out", type=Path, metavar="DIR",
                        help="folder for profile.csv, heap.png, repose.json "
                             "(default: the dump's folder)")
    parser.add_argument("--centre", type=float, nargs=2, metavar=("X", "Y"),
                        help="heap axis (m) (default: mean x, y of the beads in the upper half "
                             "of the pile)")
    parser.add_argument("--base-z", type=float, metavar="Z",
                        help="height of the floor (m) (default: the lowest bead bottom)")
    parser.add_argument("--types", type=int, nargs="+", metavar="T",
                        help="atom types that make up the heap (default: all), e.g. to leave "
                             "out a fixed base layer")
    parser.add_argument("--settled-height", type=float, metavar="H",
                        help="height (m) of the settled column the heap came from; gives the "
                             "height ratio, which tells a standing column from a slumped one "
                             "(default: unknown, the regime follows from the shape alone)")
    parser.add_argument("--disk-radius", type=float, metavar="R",
                        help="radius (m) of the finite base the heap stands on, centred on x = y "
                             "= 0: a heap whose footprint comes within "
                             f"{defaults.min_edge_clearance_diameters:g} bead diameters of its "
                             "edge is held by it (regime edge) (default: an unbounded floor)")
    parser.add_argument("--lost-below", type=float, metavar="Z",
                        help="beads whose centre lies below Z (m) fell over the base's edge: they "
                             "are counted as lost and left out; more than "
                             f"{100 * defaults.max_lost_fraction:g}%% lost is regime edge (the "
                             "pour's disk: 0) (default: none counted)")
    parser.add_argument("--fixed-base", action="store_true",
                        help="the method measures a heap held by its base's edge (a fixed-base "
                             "heap): no edge regime, the flank slope of such a heap is its angle")
    parser.add_argument("--sectors", type=int, default=defaults.n_sectors,
                        help="number of azimuthal sectors (default %(default)s)")
    parser.add_argument("--cap-fraction", type=float, default=defaults.cap_fraction,
                        help="the top cap left out of the fit: surface above this fraction of "
                             "the height (default %(default)s)")
    parser.add_argument("--toe-fraction", type=float, default=defaults.toe_fraction,
                        help="the toe left out of the fit: surface below this fraction of the "
                             "height (default %(default)s)")
    parser.set_defaults(func=run)


def run(args, extra):
    if args.sectors < 1:
        raise UserError(f"--sectors must be at least 1, got {args.sectors}")
    if not 0 <= args.toe_fraction < args.cap_fraction <= 1:
        raise UserError(f"need 0 <= --toe-fraction < --cap-fraction <= 1, got "
                        f"{args.toe_fraction} and {args.cap_fraction}")
    if args.settled_height is not None and not args.settled_height > 0:
        raise UserError(f"--settled-height must be a positive height in m, got "
                        f"{args.settled_height}")
    if args.disk_radius is not None and not args.disk_radius > 0:
        raise UserError(f"--disk-radius must be a positive radius in m, got {args.disk_radius}")
    criteria = HeapCriteria(n_sectors=args.sectors, cap_fraction=args.cap_fraction,
                            toe_fraction=args.toe_fraction, fixed_base=args.fixed_base)
    result = analyse_dump(args.dump, args.out, step=args.step, types=args.types,
                          centre=args.centre, base_z=args.base_z, criteria=criteria,
                          settled_height=args.settled_height, disk_radius=args.disk_radius,
                          lost_below_z=args.lost_below)
    print(json.dumps(result, indent=2))
    return 0
