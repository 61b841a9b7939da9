"""LAMMPS for the benchmark's peer case: its own virtual environment and running decks in it.

`.venv-lammps` holds the pinned `lammps` and `mpich` wheels of requirements-lammps.txt (LAMMPS
with the GRANULAR and MOLECULE packages, linked to that MPICH). It is separate from `.venv` so
that neither MPI leaks into the other tools. It is (re)built like scripts/flexchain's `.venv`:
from /usr/bin/python3, whenever the stamp (python version + sha256 of the requirements) differs.
"""
import hashlib
import os
import re
import shutil
import subprocess
import sys

from flexchain_tools.core.errors import UserError
from flexchain_tools.running.liggghts import REPO_ROOT
from flexchain_tools.running.run_log import OUTPUT_TAIL_LINES, LammpsError, run_checked

VENV = REPO_ROOT / ".venv-lammps"
REQUIREMENTS = REPO_ROOT / "requirements-lammps.txt"
STAMP = VENV / ".flexchain-requirements"
PYTHON = "/usr/bin/python3"

# Open MPI's launcher exports these to its children. MPICH, started from such a child (e.g. a
# test run under Open MPI's mpirun), sees PMIX_* and tries to join that job: MPI_Init aborts
# with "Fatal error in internal_Init". They are removed from the environment of LAMMPS runs.
OPEN_MPI_PREFIXES = ("OMPI_", "PMIX_", "OPAL_", "PRTE_")


def _wanted_stamp() -> str:
    version = subprocess.run([PYTHON, "--version"], stdout=subprocess.PIPE,
                             stderr=subprocess.STDOUT, encoding="utf-8", check=True).stdout
    digest = hashlib.sha256(REQUIREMENTS.read_bytes()).hexdigest()
    return f"{version.strip()} {digest}"


def ensure_lammps_env():
    """Make sure `.venv-lammps` holds requirements-lammps.txt (installing it if not); return the
    venv folder. Called before LAMMPS runs, never by the functions that only build commands."""
    if not REQUIREMENTS.is_file():
        raise UserError(f"{REQUIREMENTS} is missing: it pins the LAMMPS and MPICH packages")
    want = _wanted_stamp()
    if STAMP.is_file() and STAMP.read_text().strip() == want:
        return VENV
    print("flexchain: setting up LAMMPS in .venv-lammps (pinned in requirements-lammps.txt, "
          "about 100 MB)", file=sys.stderr)
    shutil.rmtree(VENV, ignore_errors=True)
    steps = ([PYTHON, "-m", "venv", str(VENV)],
             [str(VENV / "bin" / "pip"), "install", "--quiet", "--disable-pip-version-check",
              "-r", str(REQUIREMENTS)])
    for command in steps:
        result = subprocess.run(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, encoding="utf-8", errors="replace")
        if result.returncode != 0:
            tail = "\n".join(result.stdout.splitlines()[-OUTPUT_TAIL_LINES:])
            raise UserError(f"setting up .venv-lammps failed: `{' '.join(command)}` exited with "
                            f"code {result.returncode}; check the network and "
                            f"requirements-lammps.txt, then try again\n{tail}")
    STAMP.write_text(want + "\n")
    return VENV


def _tool(name):
    path = VENV / "bin" / name
    if not path.is_file():
        raise UserError(f"{path} is missing: .venv-lammps is not set up (`scripts/flexchain bench` "
                        "sets it up; or delete .venv-lammps and try again)")
    return path


def lmp_path():
    """The `lmp` executable of .venv-lammps (a wrapper that finds MPICH's libmpi)."""
    return _tool("lmp")


def mpirun_path():
    """MPICH's `mpirun` (hydra) of .venv-lammps."""
    return _tool("mpirun")


def environment_prefix() -> list:
    """`env` without Open MPI's variables and with one OpenMP thread per rank: the start of every
    LAMMPS command, so that a command list carries its environment wherever it is run."""
    unset = [f"--unset={name}" for name in sorted(os.environ)
             if name.startswith(OPEN_MPI_PREFIXES)]
    return ["env", *unset, "OMP_NUM_THREADS=1"]


def lammps_version() -> str:
    """E.g. '22 Jul 2025 - Update 4 (stable_22Jul2025_update4)', from the head of `lmp -h`."""
    ensure_lammps_env()
    result = subprocess.run(environment_prefix() + [str(lmp_path()), "-h"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            stdin=subprocess.DEVNULL, encoding="utf-8", errors="replace",
                            timeout=60)
    head = result.stdout.splitlines()[:4]
    release = next((m.group(1) for line in head
                    if (m := re.search(r"Simulator - (.+)$", line))), None)
    if release is None:
        raise UserError(f"cannot read the LAMMPS version from `lmp -h`: {' | '.join(head)}")
    git = next((m.group(1) for line in head if (m := re.search(r"Git info \((.+)\)", line))),
               None)
    return f"{release} ({git.split(' / ')[-1]})" if git else release


def lammps_command(input_file, nprocs=1, variables=None, log_file="log.lammps") -> list:
    """One rank runs lmp directly; more run under MPICH's mpirun, one rank bound to each core
    (as Open MPI binds LIGGGHTS's ranks by default)."""
    if nprocs < 1:
        raise UserError(f"the number of MPI ranks must be at least 1, got {nprocs}")
    launcher = [] if nprocs == 1 else [str(mpirun_path()), "-np", str(nprocs), "-bind-to", "core"]
    command = environment_prefix() + launcher + [str(lmp_path()), "-in", str(input_file),
                                                 "-log", str(log_file), "-nocite"]
    for name, value in (variables or {}).items():
        command += ["-var", name, str(value)]
    return command


def run_lammps(input_file, workdir, nprocs=1, variables=None, log_file="log.lammps",
               timeout=None) -> str:
    """Run a deck in `workdir` and return everything it printed; raise LammpsError on failure."""
    ensure_lammps_env()
    command = lammps_command(input_file, nprocs, variables, log_file)
    return run_checked(command, workdir, LammpsError, timeout)
