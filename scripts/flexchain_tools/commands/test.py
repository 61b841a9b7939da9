"""`flexchain test`: the whole test suite (pytest over tests/)."""
import subprocess
import sys

from flexchain_tools.running.liggghts import REPO_ROOT


def register(subparsers):
    parser = subparsers.add_parser(
        "test", help="run the test suite",
        description="Run the whole test suite with pytest. Extra options go to pytest.")
    parser.set_defaults(func=run, accepts_extra=True)


def run(args, extra):
    command = [sys.executable, "-m", "pytest", str(REPO_ROOT / "tests"), *extra]
    return subprocess.call(command, cwd=REPO_ROOT)
