"""Replicas of one heap case: K chain seeds, and the statistics of the angle over them.

A replica set lives in one folder: replica k (1..K) of a case with seed s runs with seed
s + k - 1 in the sub-folder seed<s + k - 1> (an ordinary run folder, see heap.py), and
summary.json beside them holds every replica's record and the aggregate, written once every
replica is complete.
"""
import functools
import json
import math
import shutil
import statistics
import sys
import threading
from dataclasses import replace
from pathlib import Path

from flexchain_tools.core.atomic import write_text_atomic
from flexchain_tools.core.errors import UserError
from flexchain_tools.measure.repose import COLUMN, EDGE, LAYER, PARTIAL, PILE, REGIMES
from flexchain_tools.model.heap_case import HeapCase, case_record
from flexchain_tools.running.heap import run_heap
from flexchain_tools.running.heap_runners import LocalRunner, Task
from flexchain_tools.running.provenance import CODE_COLUMNS, set_version, version_columns

# What a replica's record keeps of its summary's outputs: the same names and meanings.
RECORD_FIELDS = ("regime", "regime_reason", "angle_of_repose_deg", "angle_std_deg",
                 "flank_slope_deg", "flank_slope_std_deg", "centre_offset_m", "height_ratio",
                 "plateau_ratio", "settled_aspect_ratio",
                 "settled_packing", "height_m", "base_radius_m", "n_sectors_fitted", "n_beads",
                 "footprint_radius_m", "disk_radius_m", "n_beads_lost",
                 # the funnel's end: empty, jammed or not empty (heap.funnel_end); None otherwise
                 "funnel_state", "n_beads_in_funnel", "funnel_end_time_s", "funnel_risen_m",
                 "n_beads_not_poured",
                 # contact overlaps over R at rest and while the heap forms (measure/overlap.py)
                 "max_overlap_at_rest", "mean_overlap_at_rest", "max_overlap_forming",
                 "mean_overlap_forming")
# The order in which a tie between regimes is decided: a tie is never a pile.
TIE_ORDER = (COLUMN, PARTIAL, LAYER, EDGE, PILE)
NO_UNCERTAINTY = "fewer than 2 pile replicas: no uncertainty"


def replica_seeds(case: HeapCase, replicas: int) -> list:
    return [case.seed + k for k in range(replicas)]


def replica_dir(out_dir, seed) -> Path:
    return Path(out_dir) / f"seed{seed}"


def replica_record(summary: dict, run_dir) -> dict:
    """The record of one complete run: its seed, folder, RECORD_FIELDS of its outputs and the
    code version that made it (provenance.CODE_COLUMNS, empty if its summary has none)."""
    outputs = summary["outputs"]
    return {"seed": summary["inputs"]["seed"], "run_dir": str(run_dir),
            **{name: outputs.get(name) for name in RECORD_FIELDS},
            **version_columns(summary.get("code"))}


def record_version(record: dict):
    """The code version of a replica record, None if it has none."""
    return ({name: record.get(name) for name in CODE_COLUMNS} if record.get("run_identity")
            else None)


def aggregate(records) -> dict:
    """The statistics over replica records: the regime counts, the majority regime (a tie goes
    to the first of TIE_ORDER, so a tie is not a pile) and the mean, standard deviation
    (n - 1) and standard error of the angle over the pile replicas."""
    done = [r for r in records if r["regime"] in REGIMES]
    counts = {regime: sum(r["regime"] == regime for r in done) for regime in REGIMES}
    regime = max(TIE_ORDER, key=lambda g: (counts[g], -TIE_ORDER.index(g))) if done else None
    angles = [r["angle_of_repose_deg"] for r in done if r["regime"] == PILE]
    n = len(angles)
    std = statistics.stdev(angles) if n >= 2 else None
    ratios = [r["height_ratio"] for r in done if r.get("height_ratio") is not None]
    reached = [r["settled_aspect_ratio"] for r in done if r.get("settled_aspect_ratio") is not None]
    return {
        "n_replicas": len(records),
        "n_complete": len(done),
        "regime": regime,
        "regime_counts": counts,
        "n_piles": n,
        "pile_fraction": n / len(done) if done else None,
        "angle_mean_deg": statistics.fmean(angles) if n else None,
        "angle_std_deg": std,
        "angle_sem_deg": std / math.sqrt(n) if std is not None else None,
        "uncertainty_note": NO_UNCERTAINTY if n < 2 else "",
        "height_ratio_mean": statistics.fmean(ratios) if ratios else None,
        "settled_aspect_ratio_mean": statistics.fmean(reached) if reached else None,
    }


def run_replicas(case: HeapCase, out_dir, replicas: int, nprocs=2, force=False, resume=False,
                 known=None, stream=None, runner=None, allow_mixed=False,
                 processors=None) -> dict:
    """Run the replicas of `case` in out_dir (see the module's doc) and return the set's summary.

    Complete replicas (summary.json present) are kept, started ones continued; `known` maps a
    seed to the record of a replica whose folder is gone (e.g. from a study's results.csv). A
    replica that fails is listed under "failed"; summary.json is written only when none did.
    `runner` runs the replicas (default: one at a time on `nprocs` ranks). allow_mixed and
    processors: as heap.run_heap; the set's code is that of its replicas
    (provenance.set_version)."""
    out_dir = Path(out_dir)
    if out_dir.exists() and not (force or resume):
        raise UserError(f"{out_dir} exists: choose another --out, --force to replace it, "
                        "or --resume to continue it")
    if force and out_dir.exists():
        shutil.rmtree(out_dir)
    runner = runner or LocalRunner(1, nprocs, stream)
    return run_replica_sets([(case, out_dir, replicas, known)], runner, stream, allow_mixed,
                            processors)[0]


def run_replica_sets(sets, runner, stream=None, allow_mixed=False, processors=None,
                     on_set_complete=None) -> list:
    """Run the replica sets [(case, out_dir, replicas, known)] (as run_replicas) with one
    runner, so that the replicas of every set share its jobs; returns their summaries.
    on_set_complete(summaries) is called whenever the last heap of a set ends on this machine,
    with the summaries so far (None for a set with heaps still to run), so that a long study
    can write the sets it has; the calls do not overlap."""
    stream = stream or sys.stderr
    plans, tasks = [], []
    for case, out_dir, replicas, known in sets:
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        known = known or {}
        plan = []
        for seed in replica_seeds(case, replicas):
            run_dir = replica_dir(out_dir, seed)
            label = f"{out_dir.name}/{run_dir.name}"
            if (run_dir / "summary.json").is_file():
                print(f"flexchain: {label} is complete, skipped", file=stream)
                try:                # returns the summary, once it is the same case
                    outcome = run_heap(replace(case, seed=seed), run_dir, resume=True,
                                       allow_mixed=allow_mixed)
                except UserError as error:
                    outcome = error
                plan.append((seed, run_dir, outcome))
            elif seed in known and not run_dir.exists():
                print(f"flexchain: {label} is complete in the study's results, skipped",
                      file=stream)
                plan.append((seed, run_dir, known[seed]))
            else:
                task = Task(replace(case, seed=seed), run_dir, label)
                tasks.append(task)
                plan.append((seed, run_dir, task))
        plans.append((case, out_dir, plan))
    progress = _SetProgress(plans, stream, on_set_complete)
    heap = functools.partial(run_heap, allow_mixed=allow_mixed, processors=processors)
    progress.record(runner.run(tasks, progress.counting(heap)))
    return progress.summaries


class _SetProgress:
    """The summaries of replica sets as their heaps end: counting(heap) runs a heap and, when it
    was its set's last, sums the set up (a set with no heap to run is summed up at once)."""

    def __init__(self, plans, stream, on_set_complete=None):
        self.plans, self.stream, self.on_set_complete = plans, stream, on_set_complete
        self.outcomes = {}                          # run folder: summary or UserError
        self.waiting = [{run_dir for _, run_dir, o in plan if isinstance(o, Task)}
                        for _, _, plan in plans]
        self.summaries = [None] * len(plans)
        self.lock = threading.Lock()
        for index, waiting in enumerate(self.waiting):
            if not waiting:
                self._sum_up(index)

    def counting(self, heap):
        def run_and_count(case, run_dir, **options):
            try:
                outcome = heap(case, run_dir, **options)
            except UserError as error:
                self._ended(run_dir, error)
                raise
            self._ended(run_dir, outcome)
            return outcome
        return run_and_count

    def _ended(self, run_dir, outcome):
        with self.lock:
            self.outcomes[Path(run_dir)] = outcome
            for index, waiting in enumerate(self.waiting):
                if Path(run_dir) in waiting:
                    waiting.discard(Path(run_dir))
                    if not waiting:
                        self._sum_up(index)
                        if self.on_set_complete:
                            self.on_set_complete(list(self.summaries))

    def record(self, ran: dict):
        """The runner's outcomes, for the sets whose heaps did not end here (a SLURM array)."""
        self.outcomes.update({task.run_dir: outcome for task, outcome in ran.items()})
        for index, summary in enumerate(self.summaries):
            if summary is None:
                self._sum_up(index)

    def _sum_up(self, index):
        case, out_dir, plan = self.plans[index]
        self.summaries[index] = _replica_set_summary(case, out_dir, plan, self.outcomes,
                                                     self.stream)


def _replica_set_summary(case, out_dir, plan, outcomes, stream) -> dict:
    """The summary of one set, from its plan and the outcomes of its heaps by run folder."""
    records, failed = [], []
    for seed, run_dir, outcome in plan:
        if isinstance(outcome, Task):
            outcome = outcomes[outcome.run_dir]
        if isinstance(outcome, UserError):
            print(f"flexchain: {out_dir.name}/{run_dir.name} failed: {outcome}", file=stream)
            failed.append({"seed": seed, "run_dir": str(run_dir), "error": str(outcome)})
        elif "outputs" in outcome:
            records.append(replica_record(outcome, run_dir))
        else:
            records.append(outcome)          # a record from the study's results
    result = {"case": case_record(case), "replicas": records, "failed": failed,
              "aggregate": aggregate(records), "code": set_version(map(record_version, records))}
    if not failed:
        write_text_atomic(out_dir / "summary.json", json.dumps(result, indent=2))
    return result
