"""Running the heaps of a study as one SLURM job array.

Each missing replica becomes a task of one `sbatch --array` job of inputs/slurm/heap.sbatch:
task k reads line k + 1 of the array's task file (the `heap` options of its replica, its run
folder included) and runs `flexchain heap --resume` with them on the job's ranks. The command
returns once the array is submitted; a later call of the same command finds the tasks in the
study's slurm/ folder and, once none is pending or running, collects the results (a task that
ended without summary.json is a failed replica; the call after the one that reported it
submits it again, and it resumes from its restarts).

study/slurm/ holds tasks.json (per run folder: its job and task), the task files
(array-<n>.tasks) and the tasks' output (<job>_<task>.out).
"""
import json
import shlex
import shutil
import subprocess
from pathlib import Path

from flexchain_tools.core.atomic import write_text_atomic
from flexchain_tools.core.checkout import INPUTS, REPO_ROOT
from flexchain_tools.core.errors import Pending, UserError
from flexchain_tools.model.presets import PRESETS

BATCH_SCRIPT = INPUTS / "slurm" / "heap.sbatch"
LIVE_STATES = {"PENDING", "RUNNING", "CONFIGURING", "COMPLETING", "REQUEUED", "RESIZING",
               "SUSPENDED", "STAGE_OUT", "SIGNALING"}


# What sbatch and squeue print when no SLURM controller answers: no configuration found
# (configless SLURM asks DNS for one), or a controller that cannot be reached.
NO_CONTROLLER = ("Could not establish a configuration source", "Unable to contact slurm controller",
                 "Unable to establish controller machine", "Connection refused",
                 "Socket timed out", "Zero Bytes were transmitted")


def slurm_error(tool: str, what: str, stderr: str) -> UserError:
    """The UserError of a failed sbatch or squeue: one line saying that no controller answered,
    and what to check, when that is the cause; else the tool's own message."""
    message = " ".join(stderr.split())
    if any(sign in message for sign in NO_CONTROLLER):
        return UserError(f"no SLURM controller answered {tool} ({message[:120]}): check that "
                         "slurmctld runs and that this machine's slurm.conf (or $SLURM_CONF) "
                         "names it (`scontrol ping` tells), or leave out --slurm")
    return UserError(f"{what}: {message}")


def require_sbatch():
    if shutil.which("sbatch") is None or shutil.which("squeue") is None:
        raise UserError("--slurm needs SLURM's sbatch and squeue on the PATH: not found (run on "
                        "a login node of the cluster, or leave out --slurm)")


def heap_options(case) -> list:
    """The `heap` options that make `case` (make_case of these options gives it back)."""
    preset = PRESETS[case.preset.name]
    options = ["--protocol", case.protocol, "--preset", case.preset.name,
               "--chain-length", str(case.chain_length), "--mu", repr(case.mu),
               "--seed", str(case.seed)]
    tube = case.tube_diameter is not None
    if tube or case.preset.n_beads != preset.beads(case.chain_length):
        options += ["--beads", str(case.preset.n_beads)]
    if tube:              # in a given tube the beads make the H/D
        options += ["--tube-diameter", repr(float(f"{1e3 * case.tube_diameter:.12g}"))]
    elif case.protocol == "lift":
        options += ["--aspect-ratio", repr(case.aspect_ratio)]
    if case.protocol == "lift":
        options += ["--lift-speed", repr(case.preset.lift_speed)]
    elif case.protocol == "pour":
        options += ["--base", case.base]
    # --kn also sets the time step: given as the preset's own k_n, the step is computed anew
    if (case.preset.kn, case.preset.dt) != (preset.kn, preset.dt):
        options += ["--kn", repr(case.preset.kn)]
    return options


class SlurmRunner:
    """Runs the tasks of a study (heap_runners.Task) as array tasks of `nprocs` ranks each, each
    task's `heap` line with `options` added (e.g. --processors); its state lives in
    study_dir/slurm."""

    def __init__(self, study_dir, nprocs=2, stream=None, options=()):
        self.folder = Path(study_dir).resolve() / "slurm"
        self.nprocs = nprocs
        self.stream = stream
        self.options = list(options)    # `heap` options of every task beyond its case's

    def run(self, tasks, heap) -> dict:
        """The failures of the tasks once every task has ended (a task that completed is no
        longer asked for: its folder has summary.json); raises Pending while tasks are
        submitted here, pending or running."""
        if not tasks:
            return {}
        state = self._load()
        live = self._queue({entry["job"] for entry in state.values()})
        submit, running, failed = [], {}, {}
        for task in tasks:
            entry = state.get(str(task.run_dir.resolve()))
            if entry is None or entry.get("reported"):
                submit.append(task)
            elif (entry["job"], entry["task"]) in live:
                running[task] = live[(entry["job"], entry["task"])]
            else:
                failed[task] = entry
        if submit:
            job = self._submit(submit, state)
            raise Pending(
                f"submitted {len(submit)} heap(s) as SLURM job array {job} ({self.nprocs} "
                f"rank(s) each, output in {self.folder}); "
                + (self._status(running, failed, len(tasks)) if running or failed else
                   "run the same command again to collect the results once they are done"))
        if running:
            raise Pending(self._status(running, failed, len(tasks)))
        for entry in failed.values():
            entry["reported"] = True
        self._save(state)
        return {task: UserError(self._failure(entry)) for task, entry in failed.items()}

    def _status(self, running, failed, total) -> str:
        pending = sum(state == "PENDING" for state in running.values())
        return (f"{pending} pending, {len(running) - pending} running, {len(failed)} failed "
                f"of the {total} missing heap(s); run the same command again to collect the "
                "results once they are done")

    def _failure(self, entry) -> str:
        output = self.folder / f"{entry['job']}_{entry['task']}.out"
        lines = output.read_text(errors="replace").splitlines() if output.is_file() else []
        last = next((line for line in reversed(lines) if line.strip()), "no output")
        return (f"SLURM task {entry['job']}_{entry['task']} ended without a complete heap "
                f"({last.strip()}; see {output}); the next call submits it again")

    def _submit(self, tasks, state) -> str:
        self.folder.mkdir(parents=True, exist_ok=True)
        number = len(list(self.folder.glob("array-*.tasks"))) + 1
        task_file = self.folder / f"array-{number}.tasks"
        write_text_atomic(task_file, "".join(
            shlex.join([*heap_options(t.case), *self.options, "--out",
                        str(t.run_dir.resolve())]) + "\n"
            for t in tasks))
        command = ["sbatch", "--parsable", f"--array=0-{len(tasks) - 1}",
                   f"--ntasks={self.nprocs}", f"--output={self.folder / '%A_%a.out'}",
                   f"--chdir={REPO_ROOT}",
                   f"--export=ALL,TASK_FILE={task_file},FLEXCHAIN_REPO={REPO_ROOT}",
                   str(BATCH_SCRIPT)]
        result = subprocess.run(command, capture_output=True, text=True,
                                stdin=subprocess.DEVNULL)
        if result.returncode != 0:
            raise slurm_error("sbatch", "sbatch refused the job array", result.stderr)
        job = result.stdout.strip().split(";")[0]
        for k, task in enumerate(tasks):
            state[str(task.run_dir.resolve())] = {"job": job, "task": k,
                                                  "task_file": str(task_file)}
        self._save(state)
        return job

    def _queue(self, jobs) -> dict:
        """{(job, task): state} of the array tasks of `jobs` that SLURM still holds."""
        if not jobs:
            return {}
        result = subprocess.run(["squeue", "--noheader", "--array", "--format=%F %K %T"],
                                capture_output=True, text=True, stdin=subprocess.DEVNULL)
        if result.returncode != 0:
            raise slurm_error("squeue", "squeue failed", result.stderr)
        live = {}
        for line in result.stdout.splitlines():
            job, task, state = line.split()
            if job in jobs and state in LIVE_STATES:
                for k in _task_ids(task):
                    live[(job, k)] = state
        return live

    def _load(self) -> dict:
        path = self.folder / "tasks.json"
        return json.loads(path.read_text()) if path.is_file() else {}

    def _save(self, state):
        self.folder.mkdir(parents=True, exist_ok=True)
        write_text_atomic(self.folder / "tasks.json", json.dumps(state, indent=2) + "\n")


def _task_ids(text) -> list:
    """The task ids of squeue's %K: "3", or a pending range such as "[0-3,5%2]"."""
    ids = []
    for part in text.strip("[]").split("%")[0].split(","):
        low, _, high = part.partition("-")
        ids += range(int(low), int(high or low) + 1)
    return ids
