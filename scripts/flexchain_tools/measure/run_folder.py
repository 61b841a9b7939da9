"""A heap run folder as the post-processing sees it (the layout is described in heap.py).

RunFolder gives the case, the dumped steps with their bead and links dumps, the model settings
the run used and the steps at which its phases (settle, lift, rest; pour; or funnel) began and
ended.
load_summary and load_results read what `heap` and `sweep` wrote.
"""
import json
import re
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from flexchain_tools.core.errors import UserError
from flexchain_tools.model.model_settings import MODEL_SETTINGS, read_model_settings

_DUMP_NAME = re.compile(r"^heap\.(\d+)\.dump$")


def load_summary(run_dir) -> dict:
    """summary.json of a heap run folder: inputs, outputs (the angle of repose...), timings."""
    path = Path(run_dir) / "summary.json"
    if not path.is_file():
        raise UserError(f"{path} does not exist: {Path(run_dir)} is not a complete heap run "
                        "folder (summary.json is written last)")
    return _read_json(path)


# The version columns of results.csv that are text even when they look like numbers.
VERSION_TEXT_COLUMNS = ("commit", "run_identity", "measure_identity", "fingerprint")


def load_results(sweep) -> pd.DataFrame:
    """A sweep's results.csv (give the file or the sweep folder): one row per replica and per
    case, each with the code version that made it (commit, clean, run_identity,
    measure_identity; the rows of older studies may have a fingerprint instead)."""
    path = Path(sweep)
    if path.is_dir():
        path = path / "results.csv"
    if not path.is_file():
        raise UserError(f"{path} does not exist: give a sweep folder or its results.csv")
    try:
        # a commit's sha or an identity of decimal digits is text all the same
        return pd.read_csv(path, dtype={name: str for name in VERSION_TEXT_COLUMNS})
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as error:
        raise UserError(f"{path} is not a results table: {error}") from None


def _read_json(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise UserError(f"{path} cannot be read as JSON: {error}") from None


@dataclass
class RunFolder:
    path: Path
    case: dict          # case.json: {"case": ..., "prepared": {"variables": ...}}

    @classmethod
    def open(cls, path) -> "RunFolder":
        path = Path(path)
        if not path.is_dir():
            raise UserError(f"{path} is not a folder: give a heap run folder or a dump in one")
        case_file = path / "case.json"
        if not case_file.is_file():
            raise UserError(f"{case_file} does not exist: {path} is not a heap run folder "
                            "(scripts/flexchain heap writes case.json first)")
        case = _read_json(case_file)
        if "variables" not in case.get("prepared", {}) or "case" not in case:
            raise UserError(f"{case_file} lacks the case or the deck variables "
                            "(case.case, case.prepared.variables)")
        return cls(path, case)

    @classmethod
    def of_dump(cls, dump) -> "RunFolder":
        """The run folder that holds `dump`: its own folder (final.dump) or the one above
        (dump/heap.<step>.dump)."""
        dump = Path(dump).resolve()
        for folder in (dump.parent, dump.parent.parent):
            if (folder / "case.json").is_file():
                return cls.open(folder)
        raise UserError(f"{dump} is not in a heap run folder: neither {dump.parent} nor "
                        f"{dump.parent.parent} has case.json (the run's settings and links "
                        "are needed)")

    @property
    def protocol(self) -> str:
        return self.case["case"]["protocol"]

    @property
    def variables(self) -> dict:
        return self.case["prepared"]["variables"]

    def steps(self) -> list:
        """The steps of the periodic dumps dump/heap.<step>.dump, in order."""
        found = [int(m.group(1)) for m in map(_DUMP_NAME.match, _names(self.path / "dump"))
                 if m]
        if not found:
            raise UserError(f"{self.path / 'dump'} holds no heap.<step>.dump: the run has not "
                            "dumped a snapshot yet")
        return sorted(found)

    def dump_path(self, step) -> Path:
        return self.path / "dump" / f"heap.{step}.dump"

    def links_path(self, step) -> Path:
        return self.path / "links" / f"links.{step}.dump"

    def settings(self) -> dict:
        """The model parameters of the run: the settings file it read, with its deck variables
        as overrides (as -var does). A folder moved away from its checkout uses this
        checkout's inputs/model.settings."""
        named = Path(self.variables.get("settings", MODEL_SETTINGS))
        path = named if named.is_file() else MODEL_SETTINGS
        if not path.is_file():
            raise UserError(f"{self.path / 'case.json'} names the model settings {named}, which "
                            "does not exist, and there is no checkout's inputs/model.settings "
                            "either (set FLEXCHAIN_ROOT to a flexchain checkout)")
        return read_model_settings(path, overrides=self.variables)

    def phases(self) -> pd.DataFrame:
        """The phases of the run from its logs: phase, start_step, end_step (one row each)."""
        steps = {}
        logs = sorted(self.path.glob("log*.liggghts"))
        for log in logs:
            for phase, step in phase_marks(log.read_text(errors="replace")):
                first, last = steps.get(phase, (step, step))
                steps[phase] = (min(first, step), max(last, step))
        table = pd.DataFrame([(p, a, b) for p, (a, b) in steps.items()],
                             columns=["phase", "start_step", "end_step"])
        return table.sort_values("start_step", kind="stable").reset_index(drop=True)


def _names(folder: Path) -> list:
    return [p.name for p in folder.iterdir()] if folder.is_dir() else []


_THERMO_HEADER = re.compile(r"^\s*Step\s")
_MARK = re.compile(r"^flexchain: (\w+) ")
# The phases of the decks (the other "flexchain:" lines report on them: settled, finished, ...).
PHASES = ("settle", "relax", "lift", "rest", "pour", "funnel")


def phase_marks(log_text: str) -> list:
    """(phase, step) of every "flexchain: <phase> ..." line that the decks print, with the step
    of the last thermo row before it (every run prints one at its last step); a line before the
    first run gets the step of the first row (the step the run starts from).

    The lift deck's settle runs before its experiment, which it starts at step 0 with the line
    "flexchain: experiment starts at step 0": the marks before that line lie on the settle's own
    step count (and time step), so only the marks after it are kept."""
    marks, pending = [], []
    width, step = None, None
    for line in log_text.splitlines():
        fields = line.split()
        if _THERMO_HEADER.match(line):
            width = len(fields)
        elif width and len(fields) == width and fields[0].isdigit():
            step = int(fields[0])
            marks += [(phase, step) for phase in pending]
            pending = []
        else:
            mark = _MARK.match(line)
            if mark and mark.group(1) == "experiment":
                marks, pending, step = [], [], 0
            elif mark and mark.group(1) in PHASES:
                if step is None:
                    pending.append(mark.group(1))
                else:
                    marks.append((mark.group(1), step))
    return marks
