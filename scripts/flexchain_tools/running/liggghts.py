"""Running build/liggghts (serial or under mpirun); its output is read by running.run_log."""
import contextvars
import os
import shutil
from pathlib import Path

from flexchain_tools.core.checkout import REPO_ROOT
from flexchain_tools.core.errors import UserError
# (thermo_tables: the tests read LIGGGHTS output through this module)
from flexchain_tools.running.run_log import LiggghtsError, run_checked, thermo_tables  # noqa: F401

LIGGGHTS_BINARY = REPO_ROOT / "build" / "liggghts"
# Run a program so that it gets SIGKILL when its parent dies (prctl PR_SET_PDEATHSIG, through
# util-linux's setpriv). Open MPI gives each rank a process group of its own, so a kill of the
# launcher's group left the ranks running and writing for seconds; each rank and mpirun itself
# are started this way, so that a killed run stops writing at once.
DIE_WITH_PARENT = ["setpriv", "--pdeathsig", "KILL"]
# The cores of the heap that this thread runs, when several run at once (set by
# heap_runners.LocalRunner); None: all cores this process may use.
JOB_CORES = contextvars.ContextVar("job_cores", default=None)


def mpirun_prefix(nprocs: int) -> list:
    """The launcher for `nprocs` ranks: nothing for one rank, else Open MPI's mpirun.

    Up to one rank per core available to this process, each rank is bound to a core (Open MPI
    then also polls instead of yielding while it waits for a message). Beyond that the ranks
    must share cores: --oversubscribe, unbound, yielding when idle. Inside a SLURM job the
    allocation decides (Open MPI reads it), so mpirun gets only the rank count. A process
    given cores of its own (JOB_CORES, a job of heap_runners.LocalRunner) binds its ranks within
    them (--cpu-set): Open MPI ignores an inherited CPU affinity."""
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
        if JOB_CORES.get():
            prefix += ["--cpu-set", ",".join(map(str, sorted(JOB_CORES.get())))]
    else:
        prefix = [mpirun, "-np", str(nprocs), "--oversubscribe", "--bind-to", "none"]
    if os.geteuid() == 0:
        prefix.append("--allow-run-as-root")
    return prefix


def liggghts_command(input_file, nprocs=1, variables=None, log_file="log.liggghts", binary=None):
    binary = Path(binary or LIGGGHTS_BINARY)
    launcher = mpirun_prefix(nprocs)
    if launcher:
        launcher = DIE_WITH_PARENT + launcher
    command = launcher + DIE_WITH_PARENT + [str(binary), "-in", str(input_file),
                                            "-log", str(log_file)]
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
    return run_checked(command, workdir, LiggghtsError, timeout)
