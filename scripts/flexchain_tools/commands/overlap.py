"""`flexchain overlap`: how deep a heap's contacts press in, at rest and while it formed."""
import json
from pathlib import Path

from flexchain_tools.core.errors import UserError
from flexchain_tools.measure.overlap import describe_overlaps, overlap_outputs, plate_radius_of
from flexchain_tools.measure.run_folder import RunFolder


def register(subparsers):
    parser = subparsers.add_parser(
        "overlap", help="the contacts' largest and mean overlap over R of finished heaps",
        description="For each finished heap run folder, print the largest and the mean overlap "
                    "of its contacts as a fraction of the bead radius R: at rest (final.dump) "
                    "and while the heap formed (the periodic dumps of the lift, the funnel or "
                    "the pour). Counted: touching beads that are not linked, and beads on the "
                    "plate or the pour's flat disk; the tube's and funnel's walls are not. "
                    "heap writes the same figures into summary.json. See docs/heaps.md.")
    parser.add_argument("run_dirs", nargs="+", type=Path, metavar="RUN_DIR",
                        help="a heap run folder with final.dump (and summary.json for a pour)")
    parser.set_defaults(func=run)


def _plate_radius(run: RunFolder):
    case = run.case["case"]
    disk_radius = None
    if run.protocol == "pour" and case.get("base") == "flat":
        summary = run.path / "summary.json"
        if not summary.is_file():
            raise UserError(f"{summary} does not exist: the pour's disk radius comes from a "
                            "finished run's summary")
        disk_radius = json.loads(summary.read_text())["outputs"]["disk_radius_m"]
    return plate_radius_of(run.protocol, case.get("base"), disk_radius)


def run(args, extra):
    for run_dir in args.run_dirs:
        outputs = overlap_outputs(run_dir, _plate_radius(RunFolder.open(run_dir)))
        print(f"{run_dir}: {describe_overlaps(outputs)}")
    return 0
