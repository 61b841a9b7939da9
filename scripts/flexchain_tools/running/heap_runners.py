"""Running the heaps of a study on this machine: `jobs` heaps at once, each on `nprocs` ranks.

A study hands its runner the replicas to run as Tasks, with the function that runs one heap
(heap.run_heap, or a test's stand-in); the runner returns, per task, the heap's summary or the
UserError that stopped it. slurm_array.SlurmRunner does the same through a SLURM job array.
"""
import os
import queue
import sys
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from flexchain_tools.core.errors import UserError
from flexchain_tools.model.heap_case import HeapCase
from flexchain_tools.running.deck_runner import RUN_LABEL
from flexchain_tools.running.liggghts import JOB_CORES


@dataclass(frozen=True)
class Task:
    """One heap of a study: its case (seed included), run folder and a label for messages."""
    case: HeapCase
    run_dir: Path
    label: str


class LocalRunner:
    """Runs the tasks `jobs` at a time. With several jobs each gets cores of its own: job slot k
    runs on the k-th group of `nprocs` cores that this process may use (the thread that runs it
    takes that CPU affinity, which mpirun and LIGGGHTS inherit), and its progress lines carry
    the task's label."""

    def __init__(self, jobs=1, nprocs=2, stream=None):
        self.jobs = jobs
        self.nprocs = nprocs
        self.stream = stream or sys.stderr

    def run(self, tasks, heap) -> dict:
        tasks = list(tasks)
        if self.jobs == 1:
            return {task: self._run_one(task, heap) for task in tasks}
        cores = sorted(os.sched_getaffinity(0))
        slots = queue.Queue()
        for k in range(self.jobs):
            group = cores[k * self.nprocs:(k + 1) * self.nprocs]
            slots.put(set(group) if len(group) == self.nprocs else None)

        def in_slot(task):
            group = slots.get()
            try:
                if group:
                    os.sched_setaffinity(0, group)      # this thread, and what it starts
                    JOB_CORES.set(group)                # mpirun's ranks (liggghts.py)
                RUN_LABEL.set(task.label)
                return self._run_one(task, heap)
            finally:
                slots.put(group)

        with ThreadPoolExecutor(self.jobs, thread_name_prefix="heap") as pool:
            return dict(zip(tasks, pool.map(in_slot, tasks)))

    def _run_one(self, task, heap):
        print(f"flexchain: running {task.label}", file=self.stream, flush=True)
        try:
            return heap(task.case, task.run_dir, nprocs=self.nprocs,
                        resume=task.run_dir.exists())
        except UserError as error:
            return error
