"""Replicas: the statistics over chain seeds, the replica folders, skipping and continuing."""
import json
import math

import numpy as np
import pytest

from flexchain_tools.core.errors import UserError
from flexchain_tools.model.heap_case import make_case
from flexchain_tools.studies import replicas
from flexchain_tools.studies.replicas import NO_UNCERTAINTY, aggregate, run_replicas
from study_fakes import FakeHeaps


def record(regime, angle=None, seed=1, height_ratio=0.5):
    return {"seed": seed, "regime": regime, "angle_of_repose_deg": angle,
            "height_ratio": height_ratio, "settled_aspect_ratio": 3.0}


def test_the_angle_statistics_are_over_the_pile_replicas():
    angles = [31.2, 29.5, 33.0, 30.1]
    records = [record("pile", a, seed=k) for k, a in enumerate(angles)]
    records.append(record("partial", None, seed=9, height_ratio=0.9))
    a = aggregate(records)
    reference = np.array(angles)
    assert a["n_piles"] == 4 and a["n_replicas"] == a["n_complete"] == 5
    assert a["angle_mean_deg"] == pytest.approx(reference.mean())
    assert a["angle_std_deg"] == pytest.approx(reference.std(ddof=1))
    assert a["angle_sem_deg"] == pytest.approx(reference.std(ddof=1) / 2.0)
    assert a["regime"] == "pile" and a["pile_fraction"] == pytest.approx(0.8)
    assert a["regime_counts"] == {"pile": 4, "partial": 1, "column": 0, "layer": 0, "edge": 0}
    assert a["height_ratio_mean"] == pytest.approx((4 * 0.5 + 0.9) / 5)
    assert a["uncertainty_note"] == ""


def test_fewer_than_two_piles_give_no_uncertainty():
    a = aggregate([record("pile", 30.0), record("column"), record("column")])
    assert a["regime"] == "column" and a["n_piles"] == 1
    assert a["angle_mean_deg"] == 30.0
    assert a["angle_std_deg"] is None and a["angle_sem_deg"] is None
    assert a["uncertainty_note"] == NO_UNCERTAINTY
    none = aggregate([record("layer")])
    assert none["angle_mean_deg"] is None and none["uncertainty_note"] == NO_UNCERTAINTY


@pytest.mark.parametrize("regimes, majority", [
    (["pile", "partial"], "partial"),             # a tie is never a pile
    (["pile", "pile", "column", "partial"], "pile"),
    (["column", "partial"], "column"),
    (["layer", "layer", "pile"], "layer"),
])
def test_the_aggregate_regime_is_the_majority(regimes, majority):
    records = [record(g, 30.0 if g == "pile" else None) for g in regimes]
    assert aggregate(records)["regime"] == majority


def test_failed_replicas_do_not_count():
    a = aggregate([record("pile", 30.0), record("pile", 32.0),
                   {"seed": 3, "regime": "failed"}])
    assert a["n_replicas"] == 3 and a["n_complete"] == 2
    assert a["angle_mean_deg"] == pytest.approx(31.0)
    assert a["angle_sem_deg"] == pytest.approx(math.sqrt(2.0) / math.sqrt(2))


def angle_of_seed(case):
    return {"regime": "pile", "angle": 30.0 + case.seed}


def test_replica_k_uses_seed_plus_k_minus_1_in_its_own_folder(tmp_path, monkeypatch):
    fake = FakeHeaps(angle_of_seed)
    monkeypatch.setattr(replicas, "run_heap", fake)
    case = make_case("lift", 12, 0.3, "quick", seed=5)
    result = run_replicas(case, tmp_path / "set", 3)
    assert [c.seed for c, _, _ in fake.calls] == [5, 6, 7]
    assert [d.name for _, d, _ in fake.calls] == ["seed5", "seed6", "seed7"]
    assert [r["angle_of_repose_deg"] for r in result["replicas"]] == [35.0, 36.0, 37.0]
    stored = json.loads((tmp_path / "set" / "summary.json").read_text())
    assert stored["aggregate"]["angle_mean_deg"] == pytest.approx(36.0)
    assert stored["aggregate"]["angle_sem_deg"] == pytest.approx(1 / math.sqrt(3))
    assert stored["case"]["seed"] == 5 and len(stored["replicas"]) == 3


def test_a_resumed_set_skips_complete_replicas_and_continues_started_ones(tmp_path, monkeypatch,
                                                                          capsys):
    fake = FakeHeaps(angle_of_seed)
    monkeypatch.setattr(replicas, "run_heap", fake)
    case = make_case("lift", 12, 0.3, "quick")
    run_replicas(case, tmp_path / "set", 2)
    (tmp_path / "set" / "seed3").mkdir()           # a third replica, started and interrupted
    fake.calls.clear()
    result = run_replicas(case, tmp_path / "set", 3, resume=True)
    assert [(c.seed, resume) for c, _, resume in fake.calls] == [(1, True), (2, True), (3, True)]
    assert capsys.readouterr().err.count("is complete, skipped") == 2
    assert result["aggregate"]["n_replicas"] == 3
    with pytest.raises(UserError, match="exists: choose another --out"):
        run_replicas(case, tmp_path / "set", 3)


def test_a_failed_replica_is_listed_and_leaves_the_set_incomplete(tmp_path, monkeypatch):
    def response(case):
        if case.seed == 2:
            raise UserError("LIGGGHTS stopped: ERROR: test")
        return {"regime": "pile", "angle": 30.0}
    monkeypatch.setattr(replicas, "run_heap", FakeHeaps(response))
    result = run_replicas(make_case("lift", 1, 0.3, "quick"), tmp_path / "set", 3)
    assert [f["seed"] for f in result["failed"]] == [2]
    assert "ERROR: test" in result["failed"][0]["error"]
    assert result["aggregate"]["n_complete"] == 2
    assert not (tmp_path / "set" / "summary.json").exists()
