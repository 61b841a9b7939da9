"""Running build/liggghts (serial or under mpirun) and reading its log."""
import os
import re
import shutil
import subprocess
from pathlib import Path

import pandas as pd

from flexchain_tools.checkout import REPO_ROOT
from flexchain_tools.errors import UserError

LIGGGHTS_BINARY = REPO_ROOT / "build" / "liggghts"


class LiggghtsError(RuntimeError):
    """LIGGGHTS stopped with an error. `message` is its ERROR line, `output` all it printed."""

    def __init__(self, message, output):
        super().__init__(message)
        self.message = message
        self.output = output


def mpirun_prefix(nprocs: int) -> list:
    """The launcher for `nprocs` ranks: nothing for one rank, else Open MPI's mpirun.

    Up to one rank per core available to this process, each rank is bound to a core (Open MPI
    then also polls instead of yielding while it waits for a message). Beyond that the ranks
    must share cores: --oversubscribe, unbound, yielding when idle. Inside a SLURM job the
    allocation decides (Open MPI reads it), so mpirun gets only the rank count."""
    if nprocs < 1:
        raise UserError(f"the number of MPI ranks must be at least 1, got {nprocs}")
    if nprocs == 1:
        return []
    mpirun = shutil.which("mpirun")
    if mpirun is None:
        raise UserError("mpirun not found: install Debian's openmpi-bin")
    if "SLURM_JOB_ID" in os.environ:
        prefix = [mpirun, "-np", str(nprocs)]
    elif nprocs <= len(os.sched_getaffinity(0)):
        prefix = [mpirun, "-np", str(nprocs), "--bind-to", "core"]
    else:
        prefix = [mpirun, "-np", str(nprocs), "--oversubscribe", "--bind-to", "none"]
    if os.geteuid() == 0:
        prefix.append("--allow-run-as-root")
    return prefix


def liggghts_command(input_file, nprocs=1, variables=None, log_file="log.liggghts", binary=None):
    binary = Path(binary or LIGGGHTS_BINARY)
    command = mpirun_prefix(nprocs) + [str(binary), "-in", str(input_file), "-log", str(log_file)]
    for name, value in (variables or {}).items():
        command += ["-var", name, str(value)]
    return command


def run_liggghts(input_file, workdir, nprocs=1, variables=None, log_file="log.liggghts",
                 timeout=None, binary=None) -> str:
    """Run a deck in `workdir` and return everything it printed; raise LiggghtsError on failure."""
    binary = Path(binary or LIGGGHTS_BINARY)
    if not binary.exists():
        raise UserError(f"{binary} does not exist: build it with `scripts/flexchain test` "
                        "or `cmake -S . -B build && cmake --build build`")
    command = liggghts_command(input_file, nprocs, variables, log_file, binary)
    # Decoded leniently: an MPI abort on several ranks can add bytes that are not UTF-8.
    result = subprocess.run(command, cwd=workdir, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            stdin=subprocess.DEVNULL, encoding="utf-8", errors="replace",
                            timeout=timeout)
    message = run_failure(result.stdout, result.returncode, "LIGGGHTS")
    if message:
        raise LiggghtsError(message, result.stdout)
    return result.stdout


def run_failure(output: str, returncode: int, program: str):
    """Why a run of LIGGGHTS or LAMMPS failed: its first ERROR line, else `<program> exited with
    code N`; None if it succeeded (both print ERROR lines and may still exit with 0)."""
    error = re.search(r"^ERROR.*$", output, re.MULTILINE)
    if error:
        return error.group(0)
    return f"{program} exited with code {returncode}" if returncode != 0 else None


def run_loops(log_text: str) -> list:
    """(loop time in s, ranks, steps, atoms) of each finished `run` in a LIGGGHTS log."""
    return [(float(t), int(p), int(n), int(a)) for t, p, n, a in re.findall(
        r"^Loop time of (\S+) on (\d+) procs.*? for (\d+) steps with (\d+) atoms",
        log_text, re.MULTILINE)]


def thermo_tables(log_text: str) -> list:
    """The thermo output of each `run` in a LIGGGHTS log, as DataFrames with the header's columns."""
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
