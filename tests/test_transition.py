"""`transition`: the critical aspect ratio from the pile fraction, the files, and redrawing every
study's plots from its raw results (`validation-plots`)."""
import json
import math
import shutil

import numpy as np

import pandas as pd
import pytest

from flexchain_tools.core.checkout import REPO_ROOT
from flexchain_tools.cli import main
from flexchain_tools.studies import replicas
from flexchain_tools.studies.transition import critical_aspect_ratios, heap_shape, tick_values
from study_fakes import FakeHeaps

# The fake transition: a replica is a pile above an aspect ratio that depends on M and on its
# seed (seeds 1 and 2: M = 1 always; M = 12 above 1.5 and 2.5; M = 24 never up to 4).
THRESHOLDS = {1: (0.0, 0.0), 12: (1.5, 2.5), 24: (9.0, 9.0)}


def response(case):
    pile = case.aspect_ratio > THRESHOLDS[case.chain_length][case.seed - 1]
    return {"regime": "pile" if pile else "column", "angle": 30.0,
            "height_ratio": 0.3 if pile else 1.0,
            "settled_aspect_ratio": 1.1 * case.aspect_ratio}


def test_the_transition_command_writes_its_table_plot_and_critical_values(tmp_path, monkeypatch,
                                                                         capsys):
    monkeypatch.setattr(replicas, "run_heap", FakeHeaps(response))
    out = tmp_path / "transition"
    assert main(["transition", "--preset", "quick", "--chain-length", "1", "12", "24",
                 "--aspect-ratio", "1", "2", "3", "4", "--replicas", "2", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    table = pd.read_csv(out / "transition.csv")
    assert len(table) == 3 * 4 * 2
    assert list(table.columns[:8]) == ["chain_length", "aspect_ratio", "seed", "regime",
                                       "shape", "height_ratio", "angle_of_repose_deg",
                                       "flank_slope_deg"]
    assert set(table["shape"]) == {"cone", "column"}
    critical = json.loads((out / "transition.json").read_text())
    # M = 12: cone fractions 0, 0.5, 1, 1 at H/D reached 1.1, 2.2, 3.3, 4.4
    assert critical["12"]["bracket"] == pytest.approx([1.1, 2.2])
    assert critical["12"]["critical_aspect_ratio"] == pytest.approx(
        logistic_midpoint_by_grid([1.1, 2.2, 3.3, 4.4], [(0, 2), (1, 2), (2, 2), (2, 2)]),
        rel=2e-3)
    assert "lies lower" in critical["1"]["note"] and critical["1"]["critical_aspect_ratio"] is None
    assert "lies higher" in critical["24"]["note"]
    # every replica of M = 1 is a cone of 30 deg: a plateau over all four aspect ratios
    assert critical["1"]["plateau_angle_deg"] == pytest.approx(30.0)
    assert critical["1"]["plateau_aspect_ratios"] == [1.0, 2.0, 3.0, 4.0]
    assert critical["24"]["plateau_angle_deg"] is None
    assert "critical aspect ratio: 2.2" in printed and "(between 1.1 and 2.2;" in printed
    assert (out / "transition.png").read_bytes().startswith(b"\x89PNG")
    assert (out / "command.txt").is_file() and (out / "results.csv").is_file()


def test_a_stopped_transition_keeps_the_map_of_its_complete_cases(tmp_path, monkeypatch):
    """transition.csv and .json are written again with results.csv as each case completes: a
    transition stopped in its third aspect ratio leaves the map of the first two."""
    heaps = FakeHeaps(response)

    def stopped_at_three(case, run_dir, **options):
        if case.aspect_ratio == 3:
            raise KeyboardInterrupt
        return heaps(case, run_dir, **options)

    monkeypatch.setattr(replicas, "run_heap", stopped_at_three)
    out = tmp_path / "transition"
    with pytest.raises(KeyboardInterrupt):
        main(["transition", "--preset", "quick", "--chain-length", "12",
              "--aspect-ratio", "1", "2", "3", "4", "--replicas", "2", "--out", str(out)])
    assert sorted(set(pd.read_csv(out / "transition.csv")["aspect_ratio"])) == [1, 2]
    critical = json.loads((out / "transition.json").read_text())
    # M = 12: cone fractions 0 and 0.5 at H/D reached 1.1 and 2.2, as in the whole map
    assert [p["reached"] for p in critical["12"]["points"]] == pytest.approx([1.1, 2.2])
    assert [p["cones"] for p in critical["12"]["points"]] == [0.0, 0.5]
    assert critical["12"]["bracket"] == pytest.approx([1.1, 2.2])


def test_the_plots_ticks_are_the_studys_aspect_ratios_once_each():
    # chains of 1, 12 and 24 asked for H/D 1, 2 and 16 get whole chains: slightly other H/D
    asked = [1.0006, 0.982, 1.07, 2.0011, 1.965, 2.09, 16.009, 15.72]
    assert tick_values(asked) == [1.0, 2.0, 16.0]
    assert tick_values([0.5, 1, 2, 4, 8]) == [0.5, 1.0, 2.0, 4.0, 8.0]


def logistic_midpoint_by_grid(reached, counts) -> float:
    """The H/D where p = 1/2 of the logistic curve in ln(H/D) of greatest likelihood for
    (cones, replicas) at each H/D, by a search over a grid of centres and widths."""
    x = np.log(reached)
    cones = np.array([c for c, _ in counts], float)
    misses = np.array([n - c for c, n in counts], float)
    best = (-np.inf, None)
    for width in np.geomspace(0.01, 3.0, 300):
        centres = np.linspace(x.min(), x.max(), 2001)
        z = (x[None, :] - centres[:, None]) / width
        log_p, log_q = -np.logaddexp(0, -z), -np.logaddexp(0, z)
        likelihood = (cones * log_p + misses * log_q).sum(axis=1)
        k = int(np.argmax(likelihood))
        if likelihood[k] > best[0]:
            best = (likelihood[k], centres[k])
    return float(np.exp(best[1]))


def _table(points, m=12):
    """A transition table: per (H/D, [shapes], [angles or flank slopes])."""
    rows = []
    for aspect_ratio, shapes, angles in points:
        for k, (shape, angle) in enumerate(zip(shapes, angles)):
            rows.append({"chain_length": m, "aspect_ratio": aspect_ratio, "seed": k + 1,
                         "regime": "pile" if shape in ("cone", "toppled") else shape,
                         "shape": shape, "settled_aspect_ratio": aspect_ratio,
                         "angle_of_repose_deg": angle if shape == "cone" else None,
                         "flank_slope_deg": angle})
    return pd.DataFrame(rows)


def test_the_critical_aspect_ratio_is_the_logistic_midpoint_in_its_bracket():
    points = [(1.0, ["partial"] * 4, [None] * 4),
              (2.0, ["cone"] + ["partial"] * 3, [40, None, None, None]),
              (4.0, ["cone"] * 3 + ["partial"], [40, 41, 42, None]),
              (8.0, ["cone"] * 4, [40, 41, 42, 41])]
    entry = critical_aspect_ratios(_table(points))[12]
    assert [p["cones"] for p in entry["points"]] == [0.0, 0.25, 0.75, 1.0]
    assert entry["bracket"] == [2.0, 4.0]
    # the outcomes are symmetric about ln(2 sqrt 2) in ln(H/D): so is the fitted curve
    assert entry["critical_aspect_ratio"] == pytest.approx(2 * math.sqrt(2), rel=1e-4)
    assert entry["critical_aspect_ratio"] == pytest.approx(
        logistic_midpoint_by_grid([1, 2, 4, 8], [(0, 4), (1, 4), (3, 4), (4, 4)]), rel=2e-3)
    assert "logistic" in entry["critical_method"]


def test_replicas_that_separate_perfectly_take_the_geometric_mean_of_the_bracket():
    points = [(1.0, ["column"] * 3, [None] * 3), (2.0, ["partial"] * 3, [None] * 3),
              (8.0, ["cone"] * 3, [40, 41, 42])]
    entry = critical_aspect_ratios(_table(points))[12]
    assert entry["bracket"] == [2.0, 8.0]
    assert entry["critical_aspect_ratio"] == pytest.approx(4.0)
    assert "separate perfectly" in entry["critical_method"]


def test_the_plateau_is_where_the_cones_angle_no_longer_changes_with_aspect_ratio():
    points = [(2.0, ["column"] * 3, [None] * 3),
              (4.0, ["cone"] * 3, [30.0, 30.5, 29.5]),
              (8.0, ["cone"] * 3, [35.2, 34.8, 35.6]),
              (16.0, ["cone"] * 3, [35.0, 35.5, 34.5]),
              (32.0, ["cone"] * 3, [35.0, 35.5, 34.5])]
    entry = critical_aspect_ratios(_table(points))[12]
    plateau = [35.2, 34.8, 35.6] + [35.0, 35.5, 34.5] * 2
    assert entry["plateau_aspect_ratios"] == [8.0, 16.0, 32.0]
    assert entry["plateau_angle_deg"] == pytest.approx(np.mean(plateau))
    assert entry["plateau_angle_sem_deg"] == pytest.approx(np.std(plateau, ddof=1) / 3)
    # a single aspect ratio above the transition is no plateau
    entry = critical_aspect_ratios(_table(points[:3]))[12]
    assert entry["plateau_angle_deg"] is None and "no plateau" in entry["plateau_note"]


def test_a_column_that_toppled_is_no_cone_and_its_flank_is_reported_apart():
    assert heap_shape("pile", 12.0) == "toppled" and heap_shape("partial", 9.0) == "toppled"
    assert heap_shape("pile", 3.3) == "cone" and heap_shape("pile", float("nan")) == "cone"
    assert heap_shape("column", 20.0) == "column" and heap_shape("partial", 2.0) == "partial"
    points = [(4.0, ["partial"] * 3, [None] * 3),
              (8.0, ["toppled", "toppled", "cone"], [50.0, 44.0, 41.0])]
    entry = critical_aspect_ratios(_table(points))[12]
    assert [p["cones"] for p in entry["points"]] == [0.0, pytest.approx(1 / 3)]
    assert entry["critical_aspect_ratio"] is None and "lies higher" in entry["note"]
    assert entry["n_toppled"] == 2
    assert entry["toppled_flank_mean_deg"] == pytest.approx(47.0)
    assert entry["toppled_flank_sem_deg"] == pytest.approx(3.0)
    assert entry["points"][1]["cone_angle_mean_deg"] == pytest.approx(41.0)


def test_the_shape_of_a_sweep_row_comes_from_its_sector_spread(tmp_path, monkeypatch):
    monkeypatch.setattr(replicas, "run_heap", FakeHeaps(
        lambda case: {"regime": "pile", "angle": 40.0,
                      "sector_spread": 15.0 if case.seed == 1 else 2.0}))
    out = tmp_path / "transition"
    assert main(["transition", "--preset", "quick", "--chain-length", "12", "--aspect-ratio",
                 "1", "2", "--replicas", "2", "--out", str(out)]) == 0
    table = pd.read_csv(out / "transition.csv")
    by_seed = table.groupby("seed")
    assert by_seed["shape"].unique().map(list).to_dict() == {1: ["toppled"], 2: ["cone"]}
    assert by_seed["sector_std_deg"].unique().map(list).to_dict() == {1: [15.0], 2: [2.0]}
    assert table["centre_offset_m"].tolist() == [1e-4] * 4


def test_transition_needs_two_aspect_ratios(tmp_path, capsys):
    assert main(["transition", "--aspect-ratio", "2", "--out", str(tmp_path / "t")]) == 2
    assert "--aspect-ratio needs at least 2 values" in capsys.readouterr().err


def test_validation_plots_redraws_every_study_from_its_raw_results(tmp_path, monkeypatch,
                                                                   capsys):
    monkeypatch.setattr(replicas, "run_heap", FakeHeaps(response))
    studies = tmp_path / "validation"
    assert main(["transition", "--preset", "quick", "--chain-length", "12", "--aspect-ratio",
                 "1", "2", "3", "--out", str(studies / "transition")]) == 0
    assert main(["sweep", "--protocol", "lift", "--preset", "quick", "--chain-length", "1",
                 "--beads", "720", "1440", "--replicas", "2", "--out", str(studies / "beads")]) == 0
    monkeypatch.setattr(replicas, "run_heap", FakeHeaps(
        lambda case: {"regime": "pile", "angle": 20.0 + 30.0 * case.mu + case.seed}))
    assert main(["calibrate", "--protocol", "lift", "--preset", "quick", "--chain-length", "1",
                 "--target-angle", "26", "--out", str(studies / "calibration")]) == 0
    # keep only what docs/validation keeps: the raw results and command.txt
    for study in studies.iterdir():
        for path in study.iterdir():
            if path.is_dir():
                shutil.rmtree(path)
            elif path.suffix == ".png":
                path.unlink()
    capsys.readouterr()
    assert main(["validation-plots", str(studies)]) == 0
    drawn = capsys.readouterr().out.split()
    expected = {studies / "beads" / "repose_vs_M.png", studies / "beads" / "repose_vs_n_beads.png",
                studies / "transition" / "transition.png",
                studies / "calibration" / "calibration.png"}
    assert expected <= {type(studies)(p) for p in drawn}
    for path in expected:
        assert path.read_bytes().startswith(b"\x89PNG"), path


def test_validation_plots_of_a_folder_without_results_is_an_error(tmp_path, capsys):
    assert main(["validation-plots", str(tmp_path)]) == 2
    assert "holds no study results" in capsys.readouterr().err


def test_validation_plots_redraws_the_committed_studies(tmp_path, capsys):
    # their results.csv predate some of today's columns (e.g. tube_diameter_m)
    studies = tmp_path / "validation"
    raw = ("results.csv", "transition.csv", "calibration.json", "command.txt")
    for name in raw:
        for path in (REPO_ROOT / "docs" / "validation").glob(f"*/{name}"):
            (studies / path.parent.name).mkdir(parents=True, exist_ok=True)
            shutil.copy2(path, studies / path.parent.name / name)
    assert main(["validation-plots", str(studies)]) == 0
    drawn = capsys.readouterr().out.split()
    expected = {studies / path.parent.name / "repose_vs_M.png"
                for path in (REPO_ROOT / "docs" / "validation").glob("*/results.csv")}
    assert expected and expected <= {type(studies)(p) for p in drawn}
