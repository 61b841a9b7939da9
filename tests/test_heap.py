"""`scripts/flexchain heap`: the quick preset end to end on 2 ranks, resuming, bad input, and the
tube radius that gives an aspect ratio."""
import json
import math
import os
import re
import shutil
import subprocess
import sys

import pytest

from flexchain_tools.errors import UserError
from flexchain_tools.heap import (MIN_TUBE_DIAMETERS, PRESETS, by_chain_length,
                                  container_radius, lift_tube_radius, make_case, resume_points,
                                  settled_packing, tube_radius)
from flexchain_tools.liggghts import REPO_ROOT


def flexchain(*args, timeout=600):
    """The Python command line behind scripts/flexchain (the bootstrap is tested elsewhere)."""
    return subprocess.run([sys.executable, "-m", "flexchain_tools", *map(str, args)],
                          cwd=REPO_ROOT, capture_output=True, text=True, timeout=timeout,
                          env={**os.environ, "PYTHONPATH": str(REPO_ROOT / "scripts")})


def check_regime_fields(outputs, stdout):
    """Whatever the regime of a chaotic trajectory: the fields agree with it and with what the
    command printed."""
    regime = outputs["regime"]
    assert regime in ("pile", "partial", "column", "layer")
    assert 0 < outputs["plateau_ratio"] < 1.5 and outputs["height_ratio"] > 0
    if regime == "pile":
        assert outputs["regime_reason"] == "" and outputs["flank_slope_note"] is None
        assert 10.0 < outputs["angle_of_repose_deg"] < 80.0
        assert outputs["angle_of_repose_deg"] == outputs["flank_slope_deg"]
        assert f"pile: angle of repose {outputs['angle_of_repose_deg']:.1f} +- " in stdout
    else:
        assert outputs["regime_reason"] and outputs["angle_of_repose_deg"] is None
        assert outputs["angle_std_deg"] is None
        assert f"{regime}: not a pile, no angle of repose" in stdout
        if outputs["flank_slope_deg"] is not None:
            assert "not an angle of repose" in outputs["flank_slope_note"]
            assert "NOT an angle of repose" in stdout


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
    check_regime_fields(outputs, result.stdout)
    assert outputs["n_beads"] == PRESETS["quick"].n_beads
    # the settled column the deck printed, and what follows from it
    aspect_ratio = PRESETS["quick"].aspect_ratio(12)
    assert summary["inputs"]["aspect_ratio"] == aspect_ratio
    line = re.search(r"^flexchain: settled column height (\S+) m, aspect ratio H/D (\S+) "
                     r"\(target (\S+)\)", (out / "log.liggghts").read_text(), re.MULTILINE)
    height, reached, target = map(float, line.groups())
    assert target == aspect_ratio
    radius = float(summary["inputs"]["variables"]["cylinder_radius"])
    assert outputs["settled_height_m"] == height and outputs["settled_aspect_ratio"] == reached
    assert reached == pytest.approx(height / (2 * radius), rel=1e-9)
    assert outputs["height_ratio"] == pytest.approx(outputs["height_m"] / height)
    packing = 720 * math.pi * 0.002**3 / 6 / (math.pi * radius**2 * height)
    assert outputs["settled_packing"] == pytest.approx(packing) and 0.3 < packing < 0.65
    # the packing estimate behind the radius is within 20 % of the one reached
    assert reached == pytest.approx(aspect_ratio, rel=0.2)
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
    check_regime_fields(summary["outputs"], result.stdout)
    # the lift restarted from the settled column: the same column, so the same settled height
    first = json.loads((out / "summary.json").read_text())["outputs"]
    assert summary["outputs"]["settled_height_m"] == first["settled_height_m"]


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
    (["--aspect-ratio", 0], "--aspect-ratio H/D must be a positive number, got 0.0"),
    (["--aspect-ratio", 30], "needs a tube"),
    (["--protocol", "pour", "--aspect-ratio", 2], "the pour has none"),
    (["--beads", 5], "the case has 5 beads, fewer than one chain of 12"),
    (["--lift-speed", -1], "--lift-speed must lie in (0, 10] m/s, got -1.0"),
    (["--kn", 0], "--kn must be a positive stiffness (N/m), got 0.0"),
    (["--replicas", 0], "--replicas must be an integer >= 1, got 0"),
    (["--replicas", 2, "--prepare-only"], "--prepare-only prepares one run folder"),
])
def test_bad_heap_options_are_clear_errors(tmp_path, args, message):
    result = flexchain("heap", "--preset", "quick", "--out", tmp_path / "run", *args)
    assert result.returncode == 2
    assert message in result.stderr


def test_bad_options_name_the_command_in_one_line(tmp_path):
    result = flexchain("heap", "--preset", "quick", "--out", tmp_path / "run", "--aspect-ratio",
                       30)
    assert result.stderr.startswith("flexchain heap: error: --aspect-ratio 30 with 720 beads")
    assert result.stderr.count("\n") == 1 and not (tmp_path / "run").exists()


@pytest.mark.parametrize("n_beads, aspect_ratio, packing", [(2400, 1.0, 0.47), (720, 3.0, 0.43),
                                                            (20000, 2.0, 0.5)])
def test_the_tube_radius_gives_the_aspect_ratio(n_beads, aspect_ratio, packing):
    radius = tube_radius(n_beads, aspect_ratio, packing)
    # the settled column of the beads' volume at this packing, in this tube
    height = n_beads * math.pi * 0.002**3 / 6 / packing / (math.pi * radius**2)
    assert height / (2 * radius) == pytest.approx(aspect_ratio, rel=1e-12)


# The settled columns measured (docs/heaps.md, "Aspect ratio"): beads, M, tube radius (m),
# settled height (m)
SETTLED_COLUMNS = [(2400, 1, 0.01504, 0.02529), (2400, 12, 0.01504, 0.03018),
                   (2400, 24, 0.01504, 0.03100), (720, 1, 0.00698, 0.03690),
                   (720, 12, 0.00698, 0.04599), (720, 24, 0.00698, 0.04924)]


@pytest.mark.parametrize("n_beads, chain_length, radius, height", SETTLED_COLUMNS)
def test_the_packing_model_gives_the_settled_columns_measured(n_beads, chain_length, radius,
                                                             height):
    packing = n_beads * math.pi * 0.002**3 / 6 / (math.pi * radius**2 * height)
    assert settled_packing(chain_length, radius) == pytest.approx(packing, abs=0.002)
    # and the tube for the H/D reached is the tube it was measured in
    assert lift_tube_radius(n_beads, height / (2 * radius), chain_length) == pytest.approx(
        radius, rel=0.005)


def test_tables_by_chain_length_interpolate_linearly_and_hold_their_ends():
    table = ((1, 1.0), (12, 3.0), (24, 4.0))
    assert by_chain_length(table, 1) == 1.0 and by_chain_length(table, 6.5) == 2.0
    assert by_chain_length(table, 18) == 3.5 and by_chain_length(table, 48) == 4.0


def test_the_narrowest_tube_is_the_limit_of_the_aspect_ratio():
    case = make_case("lift", 12, 0.3, "quick")
    assert container_radius(case) >= MIN_TUBE_DIAMETERS * 0.002 / 2
    with pytest.raises(UserError, match=r"H/D must be at most ([\d.]+)") as error:
        make_case("lift", 12, 0.3, "quick", aspect_ratio=30.0)
    largest = float(re.search(r"at most ([\d.]+)", str(error.value)).group(1))
    make_case("lift", 12, 0.3, "quick", aspect_ratio=0.999 * largest)
    with pytest.raises(UserError):
        make_case("lift", 12, 0.3, "quick", aspect_ratio=1.01 * largest)


def test_every_preset_has_an_aspect_ratio_its_tube_can_hold():
    for preset in PRESETS.values():
        for m in (1, 4, 12, 24):
            case = make_case("lift", m, 0.3, preset.name)
            assert case.aspect_ratio == preset.aspect_ratio(m) > 0
