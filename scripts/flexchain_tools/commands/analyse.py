"""`flexchain analyse`: chain-aware statistics of a run folder's dumps (or of one dump)."""
import argparse
from pathlib import Path

from flexchain_tools.core.errors import UserError
from flexchain_tools.measure.analysis_report import analyse, write_analysis
from flexchain_tools.measure.chain_statistics import STOP_TOLERANCE_DEG

DESCRIPTION = """\
Statistics of every dumped snapshot of a heap run folder (dump/heap.<step>.dump with
links/links.<step>.dump), or of the snapshots of one dump in a run folder: coordination
(Z_nc, frictional contacts of beads that are not linked, split into the same and other chains;
Z_links; Z = Z_nc + Z_links), link gaps (touching g <= 0, slack 0 < g < l0, taut g >= l0) and
tensions, flex angles and the share at the stop theta0, the packing fraction in the heap's
core, and per chain the end-to-end distance and radius of gyration. l0, theta0 and dt are the
run's (its model settings and deck variables). Contacts: scipy's cKDTree on the dumped
positions, touching when closer than r_i + r_j. See docs/analysis.md.
Writes analysis.csv (one row per snapshot), links.csv, chains.csv, histograms.png (the last
snapshot) and time_series.png (against the phases of the log) into --out.
"""


def register(subparsers):
    parser = subparsers.add_parser(
        "analyse", help="coordination, link, flex-angle, packing and chain statistics of a run",
        description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("target", type=Path, metavar="RUN_OR_DUMP",
                        help="a heap run folder, or a dump in one")
    parser.add_argument("--out", type=Path, metavar="DIR",
                        help="output folder (default: <run>/analysis, or for a dump "
                             "<run>/analysis-<dump name>)")
    parser.add_argument("--stop-tolerance", type=float, default=STOP_TOLERANCE_DEG,
                        metavar="DEG", dest="stop_tolerance",
                        help="a flex angle is at the stop when at most theta0 + DEG "
                             "(default %(default)s)")
    parser.set_defaults(func=run)


def run(args, extra):
    if not 0 <= args.stop_tolerance <= 40:
        raise UserError(f"--stop-tolerance must lie in [0, 40] degrees, got {args.stop_tolerance}")
    analysis = analyse(args.target, stop_tolerance_deg=args.stop_tolerance)
    out = args.out
    if out is None:
        out = analysis.run.path / ("analysis" if args.target.is_dir()
                                   else f"analysis-{args.target.stem}")
    written = write_analysis(analysis, out)
    columns = ["step", "time_s", "phase", "z_mean", "z_nc_mean", "z_links_mean",
               "taut_fraction", "at_stop_fraction", "core_packing_fraction"]
    print(analysis.summary[columns].to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    print(f"wrote {', '.join(str(path) for path in written)}")
    return 0
