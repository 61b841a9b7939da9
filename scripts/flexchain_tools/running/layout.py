"""The layout of a study's heaps on this machine: how many heaps at once (--jobs), on how many
MPI ranks each (--np).

`scripts/flexchain heaps-per-hour` measures the heaps per hour of every layout that fills the
cores (jobs x ranks = cores) and stores the fastest, with the CPU model and the core count, in
layout.json in the project's cache folder (core.cache.cache_root). The studies take that
layout when it was measured on the same CPU model and core count; otherwise one heap at a time
on 2 ranks, with a hint to measure.
"""
import json
import os
import platform
import shutil
import time
from dataclasses import dataclass, replace
from pathlib import Path

from flexchain_tools.core.atomic import write_text_atomic
from flexchain_tools.core.cache import cache_root
from flexchain_tools.core.errors import UserError
from flexchain_tools.model.heap_case import case_name
from flexchain_tools.running.heap_runners import LocalRunner, Task

FALLBACK = (1, 2)           # jobs, ranks: without a measurement of this machine
HINT = ("`scripts/flexchain heaps-per-hour` measures whether more heaps at once on fewer "
        "ranks each are faster here")


def layout_path() -> Path:
    return cache_root() / "layout.json"


def cpu_model() -> str:
    """The CPU's model name (/proc/cpuinfo), else what the platform says."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith(("model name", "cpu model")):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def usable_cores() -> int:
    return len(os.sched_getaffinity(0))


def stored_layout():
    """The stored measurement if it is of this CPU model and core count, else None."""
    try:
        stored = json.loads(layout_path().read_text())
    except (OSError, ValueError):
        return None
    if stored.get("cpu_model") != cpu_model() or stored.get("cores") != usable_cores():
        return None
    return stored


@dataclass(frozen=True)
class Layout:
    jobs: int
    nprocs: int
    note: str         # how it was chosen, for the study's first line


def choose_layout(jobs, nprocs, slurm=False) -> Layout:
    """The layout of a study from its --jobs and --np (None: not given). Neither given: the
    stored measurement, else FALLBACK; one given: the other fills the cores. Locally, several
    jobs must fit the cores: jobs x ranks <= cores."""
    if jobs is not None and jobs < 1:
        raise UserError(f"--jobs must be at least 1, got {jobs}")
    if nprocs is not None and nprocs < 1:
        raise UserError(f"--np must be at least 1, got {nprocs}")
    if slurm:
        if jobs is not None:
            raise UserError("--jobs sets how many heaps run at once on this machine; with "
                            "--slurm SLURM decides: leave out --jobs")
        return Layout(1, nprocs or FALLBACK[1], "")
    cores = usable_cores()
    if jobs is None and nprocs is None:
        stored = stored_layout()
        if stored:
            return Layout(stored["jobs"], stored["np"],
                          f"{_describe(stored['jobs'], stored['np'])} at once, the fastest "
                          f"layout measured here ({layout_path()})")
        return Layout(*FALLBACK, f"{_describe(*FALLBACK)}; {HINT}")
    if jobs is None:
        jobs = max(1, cores // nprocs)
    elif nprocs is None:
        nprocs = max(1, cores // jobs)
    if jobs > 1 and jobs * nprocs > cores:
        raise UserError(f"--jobs {jobs} x --np {nprocs} = {jobs * nprocs} ranks exceed the "
                        f"{cores} cores here: give --jobs and --np with jobs x np <= {cores} "
                        "(one job may oversubscribe: --jobs 1)")
    return Layout(jobs, nprocs, f"{_describe(jobs, nprocs)}")


def _describe(jobs, nprocs) -> str:
    return (f"{jobs} heap{'s' if jobs > 1 else ''} on {nprocs} rank{'s' if nprocs > 1 else ''}"
            f"{' each' if jobs > 1 else ''}")


def candidate_layouts(cores) -> list:
    """Every (jobs, ranks) that fills `cores`: jobs x ranks = cores, most jobs first."""
    return [(jobs, cores // jobs) for jobs in range(cores, 0, -1) if cores % jobs == 0]


def measure_layouts(case, out_dir, heaps, layouts, heap, stream=None) -> list:
    """Run `heaps` replicas of `case` (seeds case.seed, ...) in each layout, in fresh folders
    out_dir/<jobs>x<ranks>/seed<S>; returns [{jobs, np, wall_s, heaps_per_hour}]."""
    rows = []
    for jobs, nprocs in layouts:
        folder = Path(out_dir) / f"{jobs}x{nprocs}"
        if folder.exists():
            shutil.rmtree(folder)
        tasks = [Task(replace(case, seed=case.seed + k), folder / f"seed{case.seed + k}",
                      f"{folder.name}/seed{case.seed + k}") for k in range(heaps)]
        started = time.monotonic()
        outcomes = LocalRunner(jobs, nprocs, stream).run(tasks, heap)
        wall = time.monotonic() - started
        failed = [(task, o) for task, o in outcomes.items() if isinstance(o, UserError)]
        if failed:
            task, error = failed[0]
            raise UserError(f"{task.label} failed, so the layout {jobs} x {nprocs} has no "
                            f"time: {error}")
        rows.append({"jobs": jobs, "np": nprocs, "wall_s": round(wall, 2),
                     "heaps_per_hour": round(heaps * 3600 / wall, 2)})
    return rows


def store_layout(rows, case, heaps) -> dict:
    """Write the fastest of `rows` to layout.json (atomically); returns what was stored."""
    best = max(rows, key=lambda row: row["heaps_per_hour"])
    stored = {"cpu_model": cpu_model(), "cores": usable_cores(), "jobs": best["jobs"],
              "np": best["np"], "case": case_name(case, replicas=heaps),
              "preset": case.preset.name, "heaps": heaps,
              "measured": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "layouts": rows}
    layout_path().parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(layout_path(), json.dumps(stored, indent=2) + "\n")
    return stored
