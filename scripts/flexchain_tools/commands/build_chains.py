"""`flexchain build-chains`: random bead chains in a container, as a LIGGGHTS data file."""
import argparse
import json
import time
from pathlib import Path

import numpy as np

from flexchain_tools.core.errors import UserError
from flexchain_tools.model.chain_builder import (Box, Cylinder, build_chains,
                                                 chains_for_fill_height, write_data_file)

DESCRIPTION = """\
Write a LIGGGHTS data file (read_data) of random, self-avoiding chains of M beads for
`atom_style hybrid granular molecular`: Atoms (id type x y z diameter density molecule, the
molecule id is the chain id), Bonds (i, i+1) and Angles (i-1, i, i+1). M = 1 gives free beads
(no Bonds or Angles sections; bond and angle types are still declared). Every gap is the
initial gap (within [0, l0]), every bend angle is at least theta0, no two beads overlap and all
lie inside the container. The container's axis is z, its base z = 0, centred on x = y = 0.
The same seed gives the same file. All lengths are in metres (SI units).
"""


def register(subparsers):
    parser = subparsers.add_parser(
        "build-chains", help="write a LIGGGHTS data file of random bead chains",
        description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("-M", "--chain-length", type=int, required=True, metavar="M",
                        help="beads per chain (>= 1)")
    amount = parser.add_mutually_exclusive_group(required=True)
    amount.add_argument("--chains", type=int, metavar="N", help="number of chains")
    amount.add_argument("--beads", type=int, metavar="N",
                        help="number of beads, rounded down to whole chains")
    amount.add_argument("--fill-height", type=float, metavar="H",
                        help="fill the container up to H (m) at the builder's packing fraction")
    container = parser.add_mutually_exclusive_group(required=True)
    container.add_argument("--cylinder", type=float, nargs=2, metavar=("RADIUS", "HEIGHT"),
                           help="cylindrical container: radius and height (m)")
    container.add_argument("--box", type=float, nargs=3, metavar=("LX", "LY", "LZ"),
                           help="box container: side lengths (m)")
    parser.add_argument("-o", "--output", type=Path, required=True, metavar="FILE",
                        help="data file to write (refuses to replace one unless --force)")
    parser.add_argument("--force", action="store_true", help="replace an existing output file")
    parser.add_argument("--diameter", type=float, default=2e-3,
                        help="bead diameter d0 (m, default %(default)s)")
    parser.add_argument("--density", type=float, default=7850.0,
                        help="bead density (kg/m^3); LIGGGHTS computes each mass from it "
                             "(default %(default)s)")
    parser.add_argument("--gap", type=float, default=0.5e-3,
                        help="initial gap between linked bead surfaces (m), within [0, l0]; "
                             "the centre distance is diameter + gap (default %(default)s)")
    parser.add_argument("--l0", type=float, default=1e-3,
                        help="largest gap of a link (m, default %(default)s)")
    parser.add_argument("--theta0", type=float, default=140.0,
                        help="smallest bend angle at a bead (deg, 180 = straight; "
                             "default %(default)s)")
    parser.add_argument("--packing", type=float, default=0.15,
                        help="volume fraction of the loose packing to build, in (0, 0.3]: the "
                             "chains start below the height that holds them at this fraction; "
                             "the achieved fraction is a little lower (about 0.14 at 0.15; "
                             "default %(default)s)")
    parser.add_argument("--seed", type=int, default=1, help="random seed (default %(default)s)")
    parser.add_argument("--domain", type=float, nargs=6,
                        metavar=("XLO", "XHI", "YLO", "YHI", "ZLO", "ZHI"),
                        help="simulation box in the data file (m) "
                             "(default: the container widened by one bead diameter)")
    parser.add_argument("--extra-bonds-per-atom", type=int, default=0, metavar="N",
                        help="room for N more bonds per atom (data-file header "
                             "'extra bond per atom'), for bonds created later "
                             "(default %(default)s)")
    parser.set_defaults(func=run)


def run(args, extra):
    if args.output.exists() and not args.force:
        raise UserError(f"{args.output} exists; use --force to replace it")
    if args.cylinder:
        container = Cylinder(*args.cylinder)
    else:
        container = Box(*args.box)
    container.validate(args.diameter)
    m = args.chain_length
    if m < 1:
        raise UserError(f"the chain length M must be at least 1, got {m}")
    if args.chains is not None:
        n_chains = args.chains
    elif args.beads is not None:
        if args.beads < m:
            raise UserError(f"--beads {args.beads} is fewer than one chain of {m} beads")
        n_chains = args.beads // m
    else:
        n_chains = chains_for_fill_height(args.fill_height, m, container, args.diameter,
                                          args.packing)
        if n_chains < 1:
            raise UserError(f"a fill height of {args.fill_height} m holds no chain of {m} beads")
    start = time.perf_counter()
    chain_set = build_chains(n_chains, m, container, diameter=args.diameter, density=args.density,
                             gap=args.gap, l0=args.l0, theta0_deg=args.theta0,
                             packing=args.packing, seed=args.seed)
    domain = None if args.domain is None else np.reshape(args.domain, (3, 2))
    write_data_file(chain_set, args.output, domain=domain,
                    extra_bonds_per_atom=args.extra_bonds_per_atom)
    print(json.dumps({
        "data_file": str(args.output), "chains": chain_set.n_chains, "chain_length": m,
        "beads": chain_set.n_beads, "bonds": chain_set.n_bonds, "angles": chain_set.n_angles,
        "fill_height_m": chain_set.fill_height, "packing": round(chain_set.packing, 4),
        "seconds": round(time.perf_counter() - start, 2)}))
    return 0
