"""Where the flexchain checkout is: the decks (inputs/), build/liggghts and tests/.

They are not part of the installed package. Reading dumps, measuring heaps and analysing run
folders need none of them; the commands that run LIGGGHTS do. The checkout is the folder named
by the environment variable FLEXCHAIN_ROOT, else the one this package lies in (scripts/ of a
checkout: the editable install of scripts/flexchain, or PYTHONPATH=scripts).
"""
import os
from pathlib import Path

from flexchain_tools.core.errors import UserError

ROOT_VARIABLE = "FLEXCHAIN_ROOT"


def _checkout_root() -> Path:
    named = os.environ.get(ROOT_VARIABLE)
    return Path(named).resolve() if named else Path(__file__).resolve().parents[3]


REPO_ROOT = _checkout_root()
INPUTS = REPO_ROOT / "inputs"      # the decks and their include files


def is_checkout(root=REPO_ROOT) -> bool:
    return (Path(root) / "inputs" / "model.settings").is_file()


def require_checkout(command: str) -> Path:
    """The checkout's folder, or a UserError saying how to point `command` at one."""
    if is_checkout():
        return REPO_ROOT
    where = (f"{ROOT_VARIABLE}={os.environ[ROOT_VARIABLE]} has" if ROOT_VARIABLE in os.environ
             else f"the installed package (in {REPO_ROOT}) has")
    raise UserError(f"`{command}` runs LIGGGHTS and needs a flexchain checkout (inputs/, "
                    f"build/liggghts), but {where} no inputs/model.settings: set "
                    f"{ROOT_VARIABLE} to the checkout's folder, or use its scripts/flexchain")
