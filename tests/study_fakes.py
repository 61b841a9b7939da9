"""A stand-in for heap.run_heap in the tests of replicas, sweeps and studies: it writes the
summary.json that a complete run would, with outputs from a given response, without LIGGGHTS."""
import hashlib
import json
import sys
import threading
import time
from pathlib import Path

from flexchain_tools.measure.identity import measure_identity
from flexchain_tools.measure.repose import PILE
from flexchain_tools.model.heap_case import case_record
from flexchain_tools.running.heap import expected_version
from flexchain_tools.studies import sweep


class FakeHeaps:
    """Call as run_heap(case, run_dir, nprocs, resume, allow_mixed, processors). `response(case)`
    returns the outputs' regime, angle and height ratio as a dict; every call is recorded in
    `calls`, the processor grids of each heap it makes in `grids`.
    The summary records the code version of the run this code prepares for the case, as a
    real run would."""

    def __init__(self, response):
        self.response = response
        self.calls = []
        self.grids = []          # the processors of each heap made

    def __call__(self, case, run_dir, nprocs=2, force=False, resume=False, allow_mixed=False,
                 processors=None):
        run_dir = Path(run_dir)
        self.calls.append((case, run_dir, resume))
        if (run_dir / "summary.json").is_file():
            return json.loads((run_dir / "summary.json").read_text())
        self.grids.append(processors)
        run_dir.mkdir(parents=True, exist_ok=True)
        values = self.response(case)
        pile = values["regime"] == PILE
        outputs = {"regime": values["regime"], "regime_reason": "" if pile else "test shape",
                   "angle_of_repose_deg": values.get("angle") if pile else None,
                   "angle_std_deg": 2.0 if pile else None,
                   "flank_slope_deg": values.get("angle"),
                   "flank_slope_std_deg": values.get("sector_spread", 2.0),
                   "centre_offset_m": values.get("centre_offset", 1e-4),
                   "height_ratio": values.get("height_ratio", 0.5), "plateau_ratio": 0.3,
                   "settled_aspect_ratio": values.get("settled_aspect_ratio",
                                                      case.aspect_ratio),
                   "settled_packing": 0.47, "height_m": 0.02, "base_radius_m": 0.03,
                   "n_sectors_fitted": 8, "n_beads": case.n_beads}
        summary = {"status": "complete", "inputs": {**case_record(case), "nprocs": nprocs},
                   "outputs": outputs, "code": expected_version(case)}
        (run_dir / "summary.json").write_text(json.dumps(summary))
        return summary


class TimedHeaps(FakeHeaps):
    """FakeHeaps that take `seconds(nprocs)` of wall time each (a sleep, no CPU) and count how
    many ran at once, and on which ranks."""

    def __init__(self, response, seconds):
        super().__init__(response)
        self.seconds = seconds
        self.running = 0
        self.most_at_once = 0
        self.ranks = set()
        self.lock = threading.Lock()

    def __call__(self, case, run_dir, nprocs=2, force=False, resume=False, allow_mixed=False,
                 processors=None):
        with self.lock:
            self.running += 1
            self.most_at_once = max(self.most_at_once, self.running)
            self.ranks.add(nprocs)
        try:
            time.sleep(self.seconds(nprocs))
            with self.lock:
                return super().__call__(case, run_dir, nprocs, force, resume, allow_mixed,
                                        processors)
        finally:
            with self.lock:
                self.running -= 1


def record_versions(case) -> dict:
    """A stand-in for heap.expected_version: a run identity hashed from the case record, with
    no folder prepared (which takes 1-10 s a case)."""
    record = json.dumps(case_record(case), sort_keys=True).encode()
    return {"commit": "test", "clean": True,
            "run_identity": hashlib.sha256(record).hexdigest()[:16],
            "measure_identity": measure_identity()}


def use_record_versions(monkeypatch):
    """In a test that times stand-in heaps, the fakes and the sweeps' version check take
    record_versions instead of preparing each case: one case, one identity, as before."""
    monkeypatch.setattr(sys.modules[__name__], "expected_version", record_versions)
    monkeypatch.setattr(sweep, "expected_version", record_versions)
