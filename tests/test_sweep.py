"""`scripts/flexchain sweep`: the grid, the replicas, results.csv and its plots, skipping complete
replicas and continuing a study from its results.csv alone.

The heaps here are made by study_fakes.FakeHeaps (summary.json as a complete run writes it), so
no LIGGGHTS run is needed; test_heap.py runs a real case end to end."""
import json
import re
import shutil

import numpy as np
import pandas as pd
import pytest

from flexchain_tools.cli import main
from flexchain_tools.model.heap_case import make_case
from flexchain_tools.studies import replicas
from flexchain_tools.studies.sweep import case_dir
from study_fakes import FakeHeaps

ANGLES = {1: 25.0, 12: 41.0}


def response(case):
    """Piles whose angle depends on M, mu and the seed; M = 24 stands as a column."""
    if case.chain_length == 24:
        return {"regime": "column", "height_ratio": 1.02}
    return {"regime": "pile", "angle": ANGLES[case.chain_length] + 10 * case.mu + case.seed}


@pytest.fixture
def fake(monkeypatch):
    heaps = FakeHeaps(response)
    monkeypatch.setattr(replicas, "run_heap", heaps)
    return heaps


def sweep(out, *options):
    return main(["sweep", "--protocol", "lift", "--preset", "quick", "--out", str(out),
                 *map(str, options)])


def test_sweep_runs_the_grid_with_replicas_and_collects_them(tmp_path, fake, capsys):
    out = tmp_path / "sweep"
    assert sweep(out, "--chain-length", 1, 12, 24, "--mu", 0.3, 0.5) == 0
    assert len(fake.calls) == 3 * 2 * 3                          # default: 3 replicas
    results = pd.read_csv(out / "results.csv")
    assert (results["row"] == "replica").sum() == 18 and (results["row"] == "aggregate").sum() == 6
    for m in (1, 12):
        for mu in (0.3, 0.5):
            rows = results[(results["chain_length"] == m) & (results["mu"] == mu)]
            angles = np.array([ANGLES[m] + 10 * mu + seed for seed in (1, 2, 3)])
            replica_rows = rows[rows["row"] == "replica"].sort_values("seed")
            assert replica_rows["angle_of_repose_deg"].tolist() == pytest.approx(angles.tolist())
            assert replica_rows["sector_std_deg"].tolist() == [2.0, 2.0, 2.0]
            total = rows[rows["row"] == "aggregate"].iloc[0]
            assert total["regime"] == "pile" and total["n_piles"] == 3
            assert total["angle_of_repose_deg"] == pytest.approx(angles.mean())
            assert total["angle_std_deg"] == pytest.approx(angles.std(ddof=1))
            assert total["angle_sem_deg"] == pytest.approx(angles.std(ddof=1) / np.sqrt(3))
    columns = results[(results["chain_length"] == 24) & (results["row"] == "aggregate")]
    assert (columns["regime"] == "column").all() and columns["angle_of_repose_deg"].isna().all()
    png = (out / "repose_vs_M.png").read_bytes()
    assert png.startswith(b"\x89PNG") and len(png) > 5000
    assert (out / "repose_vs_mu.png").is_file()
    assert (out / "command.txt").read_text() == (
        f"scripts/flexchain sweep --protocol lift --preset quick --out {out} "
        "--chain-length 1 12 24 --mu 0.3 0.5\n")
    assert "lift-M12-mu0.5-quick" in {p.name for p in out.iterdir()}


def test_a_resumed_sweep_skips_complete_replicas(tmp_path, fake, capsys):
    out = tmp_path / "sweep"
    assert sweep(out, "--chain-length", 1, "--replicas", 2) == 0
    before = pd.read_csv(out / "results.csv")
    capsys.readouterr()
    fake.calls.clear()
    assert sweep(out, "--chain-length", 1, "--replicas", 3) == 0
    assert capsys.readouterr().err.count("is complete, skipped") == 2
    assert [call[0].seed for call in fake.calls if not (call[1] / "summary.json").exists()
            or call[0].seed == 3] == [3]
    after = pd.read_csv(out / "results.csv")
    assert len(after) == len(before) + 1 and after["n_replicas"].max() == 3
    assert (out / "command.txt").read_text().count("scripts/flexchain sweep") == 2


def test_a_study_continues_from_its_results_csv_without_its_run_folders(tmp_path, fake,
                                                                        capsys):
    out = tmp_path / "study"
    assert sweep(out, "--chain-length", 1, 12, "--replicas", 2) == 0
    # Only the raw results are kept (as in docs/validation): the run folders are gone.
    for folder in [p for p in out.iterdir() if p.is_dir()]:
        shutil.rmtree(folder)
    first = pd.read_csv(out / "results.csv")
    fake.calls.clear()
    capsys.readouterr()
    assert sweep(out, "--chain-length", 1, 12, 24, "--replicas", 2) == 0
    assert {c.chain_length for c, _, _ in fake.calls} == {24}       # only the new case runs
    assert capsys.readouterr().err.count("is complete in the study's results") == 4
    again = pd.read_csv(out / "results.csv")
    old = again[again["chain_length"] < 24].reset_index(drop=True)
    pd.testing.assert_frame_equal(old[first.columns].drop(columns="run_dir"),
                                  first.drop(columns="run_dir"), check_dtype=False)


def test_a_sweep_with_fewer_cases_keeps_the_others_in_results_csv(tmp_path, fake):
    out = tmp_path / "sweep"
    assert sweep(out, "--chain-length", 1, 12, "--replicas", 1) == 0
    assert sweep(out, "--chain-length", 12, "--replicas", 2) == 0
    results = pd.read_csv(out / "results.csv")
    aggregates = results[results["row"] == "aggregate"].set_index("chain_length")
    assert aggregates.loc[1, "n_replicas"] == 1 and aggregates.loc[12, "n_replicas"] == 2


class Stopped(Exception):
    """A study stopped from outside (a killed job) in the middle of a heap."""


def test_a_stopped_sweep_keeps_the_rows_of_its_complete_cases(tmp_path, fake, monkeypatch,
                                                              capsys):
    """results.csv is written again each time a case's last replica ends: a sweep stopped in
    its second case leaves the first case's rows, and no row of the case it was in."""
    def stopped_in_second_case(case, run_dir, **options):
        if case.chain_length == 12 and case.seed == 2:
            raise Stopped
        return fake(case, run_dir, **options)

    out = tmp_path / "stopped"
    monkeypatch.setattr(replicas, "run_heap", stopped_in_second_case)
    with pytest.raises(Stopped):
        sweep(out, "--chain-length", 1, 12, 24, "--replicas", 2)
    assert "1 of 3 cases complete" in capsys.readouterr().err
    written = pd.read_csv(out / "results.csv")
    assert written["chain_length"].unique().tolist() == [1]
    assert written.groupby("row").size().to_dict() == {"aggregate": 1, "replica": 2}
    assert (out / "repose_vs_M.png").is_file()
    assert (case_dir(out, fake.calls[2][0]) / "seed1" / "summary.json").is_file()  # M = 12

    monkeypatch.setattr(replicas, "run_heap", fake)
    assert sweep(out, "--chain-length", 1, 12, 24, "--replicas", 2) == 0
    assert sweep(tmp_path / "whole", "--chain-length", 1, 12, 24, "--replicas", 2) == 0
    continued, whole = (pd.read_csv(folder / "results.csv").drop(columns="run_dir")
                        for folder in (out, tmp_path / "whole"))
    pd.testing.assert_frame_equal(continued, whole)


def test_a_sweep_on_two_jobs_writes_a_case_once_its_last_replica_ends(tmp_path, fake,
                                                                      monkeypatch, capsys):
    """With heaps of several cases at once, each write holds the cases whose replicas have all
    ended, whichever job ended them, and the writes do not overlap."""
    seen = []

    def heap_that_looks(case, run_dir, **options):
        written = out / "results.csv"
        seen.append((case.chain_length, set(pd.read_csv(written)["chain_length"])
                     if written.is_file() else set()))
        return fake(case, run_dir, **options)

    out = tmp_path / "jobs"
    monkeypatch.setattr(replicas, "run_heap", heap_that_looks)
    assert sweep(out, "--chain-length", 1, 12, 24, "--replicas", 2, "--jobs", 2, "--np", 1) == 0
    assert len(seen) == 6
    for m, cases in seen:
        assert m not in cases                   # a case is not written before its heaps end
    assert re.findall(r"(\d) of 3 cases complete", capsys.readouterr().err) == ["1", "2", "3"]
    monkeypatch.setattr(replicas, "run_heap", fake)
    assert sweep(tmp_path / "one", "--chain-length", 1, 12, 24, "--replicas", 2) == 0
    pd.testing.assert_frame_equal(*(pd.read_csv(folder / "results.csv").drop(columns="run_dir")
                                    for folder in (out, tmp_path / "one")))


def test_a_lift_at_a_tube_diameter_reports_its_lift_to_collapse_time_ratio(tmp_path, fake):
    out = tmp_path / "ratio"
    assert main(["sweep", "--protocol", "lift", "--tube-diameter", "16", "--aspect-ratio", "4",
                 "-M", "1", "--lift-speed", "0.04", "0.01", "--replicas", "2",
                 "--out", str(out)]) == 0
    results = pd.read_csv(out / "results.csv")
    for speed in (0.04, 0.01):
        rows = results[results["lift_speed"] == speed]
        # the tube rises by the settled height H = (H/D) D in H / v; a column of H falls in
        # sqrt(H / g): the fake's columns settle at the case's H/D, about 4, in a 16 mm tube
        height = rows["settled_aspect_ratio"].to_numpy() * 0.016
        expected = (height / speed) / np.sqrt(height / 9.81)
        assert rows["lift_to_collapse_ratio"].tolist() == pytest.approx(expected.tolist())
    assert results["lift_to_collapse_ratio"].max() == pytest.approx(79.2, abs=0.3)


def test_the_grid_is_the_product_of_every_list(tmp_path, fake):
    out = tmp_path / "grid"
    assert sweep(out, "--chain-length", 12, "--beads", 720, 1440, "--lift-speed", 0.1, 0.2,
                 "--kn", 1e5, "--aspect-ratio", 2, 3, "--replicas", 1) == 0
    cases = {(c.n_beads, c.preset.lift_speed, c.aspect_ratio) for c, _, _ in fake.calls}
    assert len(cases) == 8 == len(fake.calls)
    results = pd.read_csv(out / "results.csv")
    assert sorted(results["n_beads"].unique()) == [720, 1440]
    for name in ("repose_vs_M.png", "repose_vs_n_beads.png", "repose_vs_lift_speed.png",
                 "repose_vs_aspect_ratio.png"):
        assert (out / name).is_file(), name
    names = {p.name for p in out.iterdir() if p.is_dir()}
    assert "lift-M12-mu0.3-quick-N1440-v0.2-ar2" in names and len(names) == 8


def test_prepare_only_prepares_each_cases_first_replica_and_runs_nothing(tmp_path, fake, capsys):
    out = tmp_path / "prep"
    assert sweep(out, "--chain-length", 1, 12, "--seed", 4, "--prepare-only") == 0
    for m in (1, 12):
        folder = out / f"lift-M{m}-mu0.3-quick-seed4" / "seed4"
        assert (folder / "case.json").is_file() and (folder / "deck.vars").is_file()
        assert not (folder.parent / "seed5").exists()
    assert fake.calls == [] and not (out / "results.csv").exists()
    assert capsys.readouterr().out.count("prepared ") == 2
    assert sweep(out, "--chain-length", 1, "--seed", 4, "--prepare-only") == 0
    assert "kept " in capsys.readouterr().out


@pytest.mark.parametrize("command", [
    ["sweep", "--protocol", "lift"],
    ["transition", "--aspect-ratio", "1", "2"],        # the transition is of lifts
    ["calibrate", "--protocol", "lift", "--target-angle", "50"],
])
def test_every_heap_of_a_study_runs_on_its_processor_grids(command, tmp_path, fake):
    """--processors of the studies reaches each heap as heap --processors would."""
    out = tmp_path / command[0]
    assert main([*command, "--preset", "quick", "--chain-length", "12",
                 "--replicas", "2", "--np", "2", "--processors", "1x1x2", "rest=2x1x1",
                 "--out", str(out)]) == 0
    assert fake.grids and all(grids == {"": (1, 1, 2), "rest": (2, 1, 1)}
                              for grids in fake.grids)


def test_a_study_refuses_a_bad_grid_before_it_writes_anything(tmp_path, fake, capsys):
    out = tmp_path / "bad"
    assert sweep(out, "--chain-length", 12, "--np", 2, "--processors", "lift=4x1x1") == 2
    assert "4x1x1 is 4 bricks, but the run has --np 2" in capsys.readouterr().err
    assert not out.exists() and fake.calls == []


def test_prepare_only_prints_each_cases_mpirun_line_with_the_grids(tmp_path, fake, capsys):
    assert sweep(tmp_path / "prep", "--chain-length", 1, "--np", 2, "--processors", "1x1x2",
                 "--prepare-only") == 0
    assert "$(cat deck.vars) -var px 1 -var py 1 -var pz 2 -var zboundary s" \
        in capsys.readouterr().out


def test_beads_that_follow_the_chain_length_make_no_curve_of_their_own(tmp_path, fake):
    out = tmp_path / "by-M"
    assert main(["sweep", "--chain-length", "1", "12", "--replicas", "1", "--out", str(out)]) == 0
    results = pd.read_csv(out / "results.csv")
    assert sorted(results["n_beads"].unique()) == [4800, 9600]   # the default preset's, by M
    assert sorted(p.name for p in out.glob("*.png")) == ["repose_vs_M.png"]


def test_each_case_has_its_own_folder_name():
    base = make_case("lift", 12, 0.3, "default")
    assert case_dir("s", base).name == "lift-M12-mu0.3-default"
    changed = [make_case("lift", 12, 0.3, "default", beads=19200),
               make_case("lift", 12, 0.3, "default", lift_speed=0.016),
               make_case("lift", 12, 0.3, "default", kn=1e6),
               make_case("lift", 12, 0.3, "default", aspect_ratio=5),
               make_case("lift", 12, 0.3, "default", seed=2),
               make_case("lift", 12, 0.3, "quick"), make_case("lift", 12, 0.5, "default"),
               make_case("pour", 12, 0.3, "default")]
    names = [case_dir("s", c).name for c in [base, *changed]]
    assert len(set(names)) == len(names)
    assert names[1:5] == ["lift-M12-mu0.3-default-N19200", "lift-M12-mu0.3-default-v0.016",
                          "lift-M12-mu0.3-default-kn1e+06", "lift-M12-mu0.3-default-ar5"]


def test_the_default_preset_sizes_the_heap_by_chain_length():
    assert [make_case("pour", m, 0.3).n_beads for m in (1, 4, 12, 24)] == [4800, 4800, 9600, 4800]
    assert case_dir("s", make_case("pour", 12, 0.3)).name == "pour-M12-mu0.3-default"
    assert case_dir("s", make_case("pour", 1, 0.3)).name == "pour-M1-mu0.3-default"
    assert (case_dir("s", make_case("pour", 12, 0.3, beads=4800)).name
            == "pour-M12-mu0.3-default-N4800")
    assert make_case("pour", 12, 0.3, "quick").n_beads == 720


@pytest.mark.parametrize("options, message", [
    (["--replicas", 0], "--replicas must be an integer >= 1, got 0"),
    (["--chain-length", 12, 12], "the grid holds the same case twice"),
    (["--mu", 0.3, 11], r"--mu must lie in \[0, 10\], got 11.0"),
    (["--aspect-ratio", 0], "--aspect-ratio H/D must be a positive number, got 0.0"),
    (["--beads", 720, "--aspect-ratio", 40],
     r"--aspect-ratio 40 with 720 beads of M = 12 needs a tube \d\.\d\d mm wide, narrower "
     r"than 5 bead diameters \(10 mm\)"),
])
def test_bad_sweep_options_are_clear_errors(tmp_path, fake, capsys, options, message):
    assert sweep(tmp_path / "s", *options) == 2
    error = capsys.readouterr().err
    assert error.startswith("flexchain sweep: error: ") and re.search(message, error)
    assert error.count("\n") == 1
    assert fake.calls == [] and not (tmp_path / "s").exists()


def test_the_replica_set_summary_is_json(tmp_path, fake):
    out = tmp_path / "sweep"
    assert sweep(out, "--chain-length", 12, "--replicas", 2) == 0
    folder = case_dir(out, make_case("lift", 12, 0.3, "quick"))
    summary = json.loads((folder / "summary.json").read_text())
    assert [r["seed"] for r in summary["replicas"]] == [1, 2]
    assert summary["aggregate"]["n_piles"] == 2
