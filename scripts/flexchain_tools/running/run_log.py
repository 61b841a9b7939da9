"""Running LIGGGHTS or LAMMPS and reading what it prints: one parser for both codes.

LIGGGHTS descends from LAMMPS and both print the same kinds of line:
  ERROR: ...                     why a run stopped (sometimes with exit code 0)
  Step Atoms KinEng ...          the header of a thermo table, one per `run`
  Loop time of T on P procs ... for N steps with A atoms     one per finished `run`
and after each loop a timing breakdown by section. Only its layout differs:
  LIGGGHTS  `Pair  time (%) = 0.75 (60)`, with the short names Outpt and Modfy, and without the
            Bond and Modfy lines when there are no bonds or fixes (those took no time);
  LAMMPS    a table `Pair    | min | avg | max | %varavg | %total`, of which the avg is read.
Both begin with Pair and end with Other; a breakdown without either was cut off.
"""
import re
import subprocess
from typing import NamedTuple

import pandas as pd

from flexchain_tools.core.errors import UserError

SECTIONS = ("pair", "bond", "neigh", "comm", "output", "modify", "other")
_SECTION_NAMES = {"Pair": "pair", "Bond": "bond", "Neigh": "neigh", "Comm": "comm",
                  "Outpt": "output", "Output": "output", "Modfy": "modify", "Modify": "modify",
                  "Other": "other"}
_ERROR = re.compile(r"^ERROR.*$", re.MULTILINE)
_LOOP = re.compile(r"^Loop time of (\S+) on (\d+) procs.*? for (\d+) steps with (\d+) atoms",
                   re.MULTILINE)
_LIGGGHTS_SECTION = re.compile(r"^(\w+) +time \(%\) = (\S+) \(")
_LAMMPS_SECTION = re.compile(r"^(\w+)\s*\|\s*\S*\s*\|\s*(\S+)\s*\|")
OUTPUT_TAIL_LINES = 25


class RunError(RuntimeError):
    """A run stopped with an error. `message` is its ERROR line (or why else it failed), `output`
    all it printed; str() adds the output's last lines."""
    program = "the program"

    def __init__(self, message, output):
        tail = "\n".join(output.splitlines()[-OUTPUT_TAIL_LINES:])
        super().__init__(f"{message}\n--- last lines of the {self.program} output ---\n{tail}")
        self.message = message
        self.output = output


class LiggghtsError(RunError):
    program = "LIGGGHTS"


class LammpsError(RunError):
    program = "LAMMPS"


def failure(output: str, returncode: int, program: str):
    """Why a run failed: its first ERROR line, else `<program> exited with code N`; None if it
    succeeded (both codes print ERROR lines and may still exit with 0)."""
    error = _ERROR.search(output)
    if error:
        return error.group(0)
    return f"{program} exited with code {returncode}" if returncode != 0 else None


def run_checked(command, workdir, error_class, timeout=None) -> str:
    """Run `command` in `workdir` and return everything it printed; raise `error_class` (a
    RunError) with the reason if it failed or ran longer than `timeout` seconds."""
    try:
        # Decoded leniently: an MPI abort on several ranks can add bytes that are not UTF-8.
        result = subprocess.run(command, cwd=workdir, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                encoding="utf-8", errors="replace", timeout=timeout)
    except subprocess.TimeoutExpired as expired:
        output = expired.output or ""
        if isinstance(output, bytes):
            output = output.decode(errors="replace")
        raise error_class(f"{error_class.program} did not finish within {timeout} s "
                          f"(in {workdir})", output) from None
    message = failure(result.stdout, result.returncode, error_class.program)
    if message:
        raise error_class(message, result.stdout)
    return result.stdout


class Loop(NamedTuple):
    """One finished `run`: its loop time (s), ranks, steps and atoms."""
    seconds: float
    nprocs: int
    steps: int
    atoms: int


def run_loops(log_text: str) -> list:
    """The Loop of each finished `run` in a log or screen output, in order."""
    return [Loop(float(t), int(p), int(n), int(a)) for t, p, n, a in _LOOP.findall(log_text)]


def last_run_timing(log_text: str, program: str) -> dict:
    """The last finished run of a log: {loop_time (s), nprocs, steps, atoms, breakdown:
    {section: s} for every name in SECTIONS}."""
    loops = list(_LOOP.finditer(log_text))
    if not loops:
        raise UserError(f"no 'Loop time of ...' line in the {program} output: the run did not "
                        "finish")
    last = loops[-1]
    found = {}
    for line in log_text[last.end():].splitlines():
        match = _LIGGGHTS_SECTION.match(line) or _LAMMPS_SECTION.match(line)
        if match and match.group(1) in _SECTION_NAMES:
            found[_SECTION_NAMES[match.group(1)]] = float(match.group(2))
            if match.group(1) == "Other":
                break
    if "pair" not in found or "other" not in found:
        raise UserError(f"the timing breakdown of the last run in the {program} output is cut "
                        f"off (it has {', '.join(found) or 'no section'}; Pair to Other expected)")
    return {"loop_time": float(last.group(1)), "nprocs": int(last.group(2)),
            "steps": int(last.group(3)), "atoms": int(last.group(4)),
            "breakdown": {name: found.get(name, 0.0) for name in SECTIONS}}


def liggghts_thermo_name(keyword: str) -> str:
    """The column name that LIGGGHTS prints in its thermo header for a `thermo_style custom`
    keyword that is a compute, fix or variable (c_ID, f_ID, v_ID): the first 8 characters of the
    ID (its thermo.cpp), so `v_ke_per_bead` is `ke_per_b`. (LAMMPS prints the keyword whole.)"""
    if keyword[:2] not in ("c_", "f_", "v_"):
        raise ValueError(f"not a compute, fix or variable keyword: {keyword}")
    return keyword[2:10]


def thermo_tables(log_text: str) -> list:
    """The thermo output of each `run` in a log, as DataFrames with the header's columns."""
    tables = []
    lines = log_text.splitlines()
    i = 0
    while i < len(lines):
        columns = lines[i].split()
        if columns[:1] == ["Step"]:
            rows = []
            i += 1
            while i < len(lines):
                fields = lines[i].split()
                if len(fields) != len(columns):
                    break
                try:
                    rows.append([float(x) for x in fields])
                except ValueError:
                    break
                i += 1
            tables.append(pd.DataFrame(rows, columns=columns))
        else:
            i += 1
    return tables
