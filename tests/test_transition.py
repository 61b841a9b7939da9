"""`transition`: the critical aspect ratio from the pile fraction, the files, and redrawing every
study's plots from its raw results (`validation-plots`)."""
import json
import shutil

import pandas as pd
import pytest

from flexchain_tools.core.checkout import REPO_ROOT
from flexchain_tools.cli import main
from flexchain_tools.studies import replicas
from flexchain_tools.studies.transition import critical_aspect_ratios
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
    assert list(table.columns[:7]) == ["chain_length", "aspect_ratio", "seed", "regime",
                                       "height_ratio", "angle_of_repose_deg",
                                       "settled_aspect_ratio"]
    critical = json.loads((out / "transition.json").read_text())
    # M = 12: pile fractions 0, 0.5, 1, 1 at H/D reached 1.1, 2.2, 3.3, 4.4: one half is
    # reached at 2.2 exactly
    assert critical["12"]["critical_aspect_ratio"] == pytest.approx(2.2)
    assert "lies lower" in critical["1"]["note"] and critical["1"]["critical_aspect_ratio"] is None
    assert "lies higher" in critical["24"]["note"]
    assert "critical aspect ratio: 2.2" in printed
    assert (out / "transition.png").read_bytes().startswith(b"\x89PNG")
    assert (out / "command.txt").is_file() and (out / "results.csv").is_file()


def test_the_critical_aspect_ratio_is_interpolated_in_the_pile_fraction():
    rows = []
    for ar, piles in [(1.0, 0), (2.0, 1), (4.0, 3), (8.0, 4)]:      # of 4 replicas each
        for k in range(4):
            rows.append({"chain_length": 12, "aspect_ratio": ar, "seed": k + 1,
                         "regime": "pile" if k < piles else "partial",
                         "settled_aspect_ratio": ar})
    entry = critical_aspect_ratios(pd.DataFrame(rows))[12]
    # between H/D 2 (1/4 piles) and 4 (3/4 piles): 2 + (0.5 - 0.25) / 0.5 * 2 = 3
    assert entry["critical_aspect_ratio"] == pytest.approx(3.0)
    assert [p["piles"] for p in entry["points"]] == [0.0, 0.25, 0.75, 1.0]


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
