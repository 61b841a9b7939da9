"""Studies on this machine: --jobs heaps at once on --np ranks each, the layout that
`heaps-per-hour` measures and stores, and the errors of bad layouts. The heaps are
study_fakes.TimedHeaps (sleeps, no LIGGGHTS)."""
import json
import re

import pandas as pd
import pytest

from flexchain_tools.running import layout

from flexchain_tools.cli import main
from flexchain_tools.commands import heaps_per_hour
from flexchain_tools.running.deck_runner import Progress
from flexchain_tools.studies import replicas
from study_fakes import TimedHeaps, use_record_versions


def pile(case):
    return {"regime": "pile", "angle": 30.0 + case.seed}


def sweep(out, *options):
    return main(["sweep", "--protocol", "lift", "--preset", "quick", "--out", str(out),
                 "--chain-length", "1", "12", "--replicas", "2", *map(str, options)])


@pytest.fixture
def two_cores(monkeypatch):
    monkeypatch.setattr(layout, "usable_cores", lambda: 2)
    monkeypatch.setattr(layout, "cpu_model", lambda: "Test CPU 2000")
    use_record_versions(monkeypatch)      # the heaps' times are the stand-ins' sleeps only


def test_jobs_run_heaps_at_once_and_give_the_results_of_one_at_a_time(tmp_path, monkeypatch,
                                                                     two_cores, capsys):
    heaps = TimedHeaps(pile, lambda nprocs: 0.2)
    monkeypatch.setattr(replicas, "run_heap", heaps)
    assert sweep(tmp_path / "one", "--jobs", 1, "--np", 2) == 0
    assert heaps.most_at_once == 1 and heaps.ranks == {2}
    heaps = TimedHeaps(pile, lambda nprocs: 0.2)
    monkeypatch.setattr(replicas, "run_heap", heaps)
    capsys.readouterr()
    assert sweep(tmp_path / "two", "--jobs", 2, "--np", 1) == 0
    assert heaps.most_at_once == 2 and heaps.ranks == {1}     # across the cases' replicas
    err = capsys.readouterr().err
    assert "flexchain: 2 heaps on 1 rank each" in err and err.count("flexchain: running ") == 4
    one, two = (pd.read_csv(tmp_path / name / "results.csv") for name in ("one", "two"))
    pd.testing.assert_frame_equal(one.drop(columns="run_dir"), two.drop(columns="run_dir"))


def test_progress_lines_name_the_heap_when_several_run():
    class Lines(list):
        def write(self, text):
            self.append(text)

        def flush(self):
            pass
    lines = Lines()
    progress = Progress(1000, stream=lines, every=0.0, label="lift-M12-mu0.3-quick/seed2")
    progress.report(10)
    assert "".join(lines).startswith("flexchain heap lift-M12-mu0.3-quick/seed2:   1.0% of at")


def test_heaps_per_hour_stores_the_faster_layout_that_studies_then_use(tmp_path, monkeypatch,
                                                                      two_cores, capsys):
    # 2 ranks make a heap only 1.2 times faster: 2 heaps at once on 1 rank each win
    heaps = TimedHeaps(pile, lambda nprocs: 0.24 if nprocs == 1 else 0.2)
    monkeypatch.setattr(heaps_per_hour, "run_heap", heaps)
    assert main(["heaps-per-hour", "--preset", "quick", "--out", str(tmp_path / "hph")]) == 0
    printed = capsys.readouterr().out
    stored = json.loads(layout.layout_path().read_text())
    assert (stored["jobs"], stored["np"]) == (2, 1)
    assert stored["cpu_model"] == "Test CPU 2000" and stored["cores"] == 2
    assert [(row["jobs"], row["np"]) for row in stored["layouts"]] == [(2, 1), (1, 2)]
    assert len(heaps.calls) == 8 and heaps.most_at_once == 2
    rates = {(row["jobs"], row["np"]): row["heaps_per_hour"] for row in stored["layouts"]}
    assert rates[(2, 1)] > rates[(1, 2)]
    assert re.search(r"^ +2 +1 +\S+ +\S+$", printed, re.MULTILINE)
    assert "fastest: 2 at once x 1 rank(s)" in printed
    # a study without --jobs and --np takes the stored layout
    study = TimedHeaps(pile, lambda nprocs: 0.0)
    monkeypatch.setattr(replicas, "run_heap", study)
    assert sweep(tmp_path / "sweep") == 0
    assert study.ranks == {1} and "the fastest layout measured here" in capsys.readouterr().err
    # on another CPU the measurement does not count: 1 heap on 2 ranks, and a hint
    monkeypatch.setattr(layout, "cpu_model", lambda: "Other CPU")
    study = TimedHeaps(pile, lambda nprocs: 0.0)
    monkeypatch.setattr(replicas, "run_heap", study)
    assert sweep(tmp_path / "other") == 0
    assert study.ranks == {2} and study.most_at_once == 1
    assert "scripts/flexchain heaps-per-hour` measures" in capsys.readouterr().err


def test_heaps_per_hour_times_the_case_it_is_given(tmp_path, monkeypatch, two_cores, capsys):
    heaps = TimedHeaps(pile, lambda nprocs: 0.0)
    monkeypatch.setattr(heaps_per_hour, "run_heap", heaps)
    assert main(["heaps-per-hour", "--preset", "quick", "--protocol", "lift", "-M", "1",
                 "--tube-diameter", "16", "--aspect-ratio", "2", "--lift-speed", "0.04",
                 "--seed", "5", "--heaps", "2", "--out", str(tmp_path / "hph")]) == 0
    stored = json.loads(layout.layout_path().read_text())
    assert stored["case"] == "lift-M1-mu0.3-quick-N829-v0.04-D16mm-seed5-x2"
    cases = [call[0] for call in heaps.calls]
    assert {(c.protocol, c.chain_length, c.tube_diameter, c.preset.lift_speed) for c in cases} == {
        ("lift", 1, 0.016, 0.04)}
    assert sorted(c.seed for c in cases) == [5, 5, 6, 6]
    assert ("2 heaps of lift-M1-mu0.3-quick-N829-v0.04-D16mm-seed5-x2 (seeds 5-6"
            in capsys.readouterr().out)


@pytest.mark.parametrize("options, message", [
    (["--jobs", 0], "--jobs must be at least 1, got 0"),
    (["--np", 0], "--np must be at least 1, got 0"),
    (["--jobs", 2, "--np", 2], "--jobs 2 x --np 2 = 4 ranks exceed the 2 cores here: give "
                               "--jobs and --np with jobs x np <= 2"),
    (["--jobs", 2, "--slurm"], "--jobs sets how many heaps run at once on this machine; with "
                               "--slurm SLURM decides: leave out --jobs"),
])
def test_bad_layouts_are_clear_errors(tmp_path, monkeypatch, two_cores, capsys, options,
                                      message):
    heaps = TimedHeaps(pile, lambda nprocs: 0.0)
    monkeypatch.setattr(replicas, "run_heap", heaps)
    for command in (["sweep"], ["transition", "--aspect-ratio", "1", "2"],
                    ["calibrate", "--target-angle", "30", "40"]):
        assert main([*command, "--preset", "quick", "--chain-length", "1", "12",
                     "--out", str(tmp_path / "s"), *map(str, options)]) == 2
        error = capsys.readouterr().err
        assert error.startswith(f"flexchain {command[0]}: error: {message}")
        assert error.count("\n") == 1
    assert heaps.calls == [] and not (tmp_path / "s").exists()


def test_slurm_without_sbatch_is_a_clear_error(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("PATH", str(tmp_path))
    assert sweep(tmp_path / "s", "--slurm") == 2
    assert capsys.readouterr().err == (
        "flexchain sweep: error: --slurm needs SLURM's sbatch and squeue on the PATH: not found "
        "(run on a login node of the cluster, or leave out --slurm)\n")
