"""The `scripts/flexchain` command line: one sub-command per module in `commands/`."""
import argparse
import importlib
import sys

from flexchain_tools.core.checkout import require_checkout
from flexchain_tools.core.errors import Pending, UserError

# Each module defines register(subparsers), which adds its parser with `func` set to its runner.
COMMAND_MODULES = ["heap", "sweep", "calibrate", "transition", "heaps_per_hour",
                   "validation_plots", "bench", "build_chains", "repose", "analyse", "vtp",
                   "decompose", "overlap", "test"]
# The commands that run LIGGGHTS (or the tests) and so need the checkout, not only the package.
CHECKOUT_COMMANDS = {"heap", "sweep", "calibrate", "transition", "heaps-per-hour", "bench",
                     "test"}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="scripts/flexchain",
        description="DEM simulation of flexible granular chains with LIGGGHTS.",
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMAND_MODULES:
        importlib.import_module(f"flexchain_tools.commands.{name}").register(subparsers)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    args, extra = parser.parse_known_args(argv)
    args.argv = argv       # the command line as given, for the studies' command.txt
    if extra and not getattr(args, "accepts_extra", False):
        parser.error(f"unrecognized arguments: {' '.join(extra)}")
    try:
        if args.command in CHECKOUT_COMMANDS:
            require_checkout(args.command)
        return args.func(args, extra) or 0
    except Pending as submitted:      # handed to SLURM: a later call collects the results
        print(f"flexchain {args.command}: {submitted}")
        return 0
    except UserError as error:
        print(f"flexchain {args.command}: error: {error}", file=sys.stderr)
        return 2
