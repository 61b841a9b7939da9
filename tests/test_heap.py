"""`scripts/flexchain heap`: the quick preset end to end on 2 ranks, resuming, and bad input."""
import json
import os
import re
import shutil
import subprocess
import sys

import pytest

from flexchain_tools.heap import PRESETS, resume_points
from flexchain_tools.liggghts import REPO_ROOT


def flexchain(*args, timeout=600):
    """The Python command line behind scripts/flexchain (the bootstrap is tested elsewhere)."""
    return subprocess.run([sys.executable, "-m", "flexchain_tools", *map(str, args)],
                          cwd=REPO_ROOT, capture_output=True, text=True, timeout=timeout,
                          env={**os.environ, "PYTHONPATH": str(REPO_ROOT / "scripts")})


@pytest.fixture(scope="module")
def quick_heap(liggghts_binary, tmp_path_factory):
    out = tmp_path_factory.mktemp("heap") / "quick"
    result = flexchain("heap", "--preset", "quick", "--chain-length", 12, "--mu", 0.3,
                       "--np", 2, "--out", out)
    assert result.returncode == 0, result.stderr[-3000:]
    return out, result


def test_quick_heap_runs_end_to_end_on_two_ranks(quick_heap):
    out, result = quick_heap
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "complete"
    assert summary["inputs"]["nprocs"] == 2 and summary["inputs"]["chain_length"] == 12
    outputs = summary["outputs"]
    assert outputs["status"] == "heap"
    assert 10.0 < outputs["angle_of_repose_deg"] < 70.0
    assert outputs["n_beads"] == PRESETS["quick"].n_beads
    assert summary["liggghts_version"].startswith("LIGGGHTS-PUBLIC 3.8.0")
    timings = summary["timings"]
    assert set(timings) >= {"build_chains_s", "liggghts_s", "analysis_s", "total_s", "steps",
                            "bead_steps_per_s"}
    # the steps of every run in the log, counted here independently
    log_steps = re.findall(r"^Loop time of \S+ on 2 procs for (\d+) steps",
                           (out / "log.liggghts").read_text(), re.MULTILINE)
    assert timings["steps"] == sum(map(int, log_steps)) > 100000
    assert timings["bead_steps_per_s"] == pytest.approx(
        720 * timings["steps"] / timings["liggghts_s"], rel=0.01)
    assert f"{timings['steps']} steps in" in result.stdout
    assert f"angle of repose {outputs['angle_of_repose_deg']:.1f}" in result.stdout
    assert "% of at most" in result.stderr and "ETA <=" in result.stderr   # progress
    log = (out / "log.liggghts").read_text()
    assert "on 2 procs" in log and "flexchain: lift by" in log
    assert "unoptimized" not in log
    for name in ("heap.png", "profile.csv", "final.dump", "final.restart",
                 "restart/settled.restart", "restart/lifted.restart", "chains.data"):
        assert (out / name).is_file(), name
    assert list((out / "vtk").glob("heap_*.vtk")) and list((out / "links").glob("links.*.dump"))


def test_an_existing_run_folder_is_never_overwritten(quick_heap):
    out, _ = quick_heap
    before = (out / "summary.json").read_text()
    result = flexchain("heap", "--preset", "quick", "--out", out)
    assert result.returncode == 2
    assert "exists: choose another --out, --force to replace it, or --resume" in result.stderr
    assert (out / "summary.json").read_text() == before


def test_resume_continues_from_the_last_restart(quick_heap, tmp_path):
    out, _ = quick_heap
    # An interrupted run: the lift's and the rest's files are gone, the settle is complete.
    copy = tmp_path / "interrupted"
    shutil.copytree(out, copy)
    for name in ("summary.json", "final.dump", "final.restart", "restart/lifted.restart",
                 "restart/rest.a.restart", "restart/rest.b.restart"):
        (copy / name).unlink(missing_ok=True)
    assert resume_points(copy, "lift")[0][0] == 2
    result = flexchain("heap", "--preset", "quick", "--chain-length", 12, "--mu", 0.3,
                       "--np", 2, "--out", copy, "--resume")
    assert result.returncode == 0, result.stderr[-3000:]
    resumed_log = (copy / "log.resume1.liggghts").read_text()
    assert "restart/settled.restart" in resumed_log and "flexchain: lift by" in resumed_log
    assert (copy / "log.liggghts").read_text() == (out / "log.liggghts").read_text()
    summary = json.loads((copy / "summary.json").read_text())
    assert 10.0 < summary["outputs"]["angle_of_repose_deg"] < 70.0


def test_resume_with_other_options_is_refused(quick_heap):
    out, _ = quick_heap
    (out / "summary.json").rename(out / "summary.json.kept")
    try:
        result = flexchain("heap", "--preset", "quick", "--chain-length", 4, "--out", out,
                           "--resume")
    finally:
        (out / "summary.json.kept").rename(out / "summary.json")
    assert result.returncode == 2
    assert "holds another case" in result.stderr


@pytest.mark.parametrize("args, message", [
    (["--chain-length", 0], "--chain-length M must be an integer >= 1, got 0"),
    (["--mu", -0.1], "--mu must lie in [0, 10], got -0.1"),
    (["--chain-length", 1000], "fewer than one chain of 1000"),
    (["--np", 0], "--np must be at least 1, got 0"),
])
def test_bad_heap_options_are_clear_errors(tmp_path, args, message):
    result = flexchain("heap", "--preset", "quick", "--out", tmp_path / "run", *args)
    assert result.returncode == 2
    assert message in result.stderr
