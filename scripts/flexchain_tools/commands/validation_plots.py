"""`flexchain validation-plots`: redraw every study's plots from its committed raw results."""
from pathlib import Path

from flexchain_tools.core.errors import UserError
from flexchain_tools.running.liggghts import REPO_ROOT
from flexchain_tools.studies.validation_plots import redraw


def register(subparsers):
    parser = subparsers.add_parser(
        "validation-plots", help="redraw the studies' plots from their raw results",
        description="Redraw the plots of every study folder below FOLDER from its raw results "
                    "(results.csv, transition.csv, calibration.json), without the run folders: "
                    "the plots of docs/validation.md come from docs/validation/.")
    parser.add_argument("folder", type=Path, nargs="?", default=REPO_ROOT / "docs" / "validation",
                        help="folder of study folders (default docs/validation)")
    parser.set_defaults(func=run)


def run(args, extra):
    if not args.folder.is_dir():
        raise UserError(f"{args.folder} is not a folder")
    drawn = redraw(args.folder)
    if not drawn:
        raise UserError(f"{args.folder} holds no study results (results.csv, transition.csv "
                        "or calibration.json)")
    for path in drawn:
        print(path)
    return 0
