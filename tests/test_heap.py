"""`scripts/flexchain heap`: the quick preset end to end on 2 ranks, resuming, bad input, and the
tube radius that gives an aspect ratio."""
import json
import math
import re
import subprocess
import sys

import numpy as np
import pytest

from conftest import flexchain
from flexchain_tools.core.checkout import REPO_ROOT
from flexchain_tools.core.errors import UserError
from flexchain_tools.measure.data_file import read_data_snapshot
from flexchain_tools.measure.dump import read_snapshot
from flexchain_tools.model.heap_case import (MIN_TUBE_DIAMETERS, container_radius,
                                             lift_tube_radius, make_case, settled_packing,
                                             tube_aspect_ratio, tube_radius)
from flexchain_tools.model.presets import PRESET_TUBE_DIAMETERS, PRESETS, by_chain_length
from flexchain_tools.model.rough_base import BASE_MOLECULE


def check_regime_fields(outputs, stdout, protocol="lift"):
    """Whatever the regime of a chaotic trajectory: the fields agree with it and with what the
    command printed. (The pour has no settled column, so no height ratio.)"""
    regime = outputs["regime"]
    assert regime in ("pile", "partial", "column", "layer")
    assert 0 < outputs["plateau_ratio"] < 1.5
    if protocol == "lift":
        assert outputs["height_ratio"] > 0
    else:
        assert outputs["height_ratio"] is None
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
    result = flexchain("heap", "--protocol", "lift", "--preset", "quick", "--chain-length", 12,
                       "--mu", 0.3,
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
    assert f"{timings['steps']} steps in" in result.stdout
    assert "% of about" in result.stderr and "ETA about" in result.stderr   # progress
    assert "(at most " in result.stderr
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
    result = flexchain("heap", "--protocol", "lift", "--preset", "quick", "--out", out)
    assert result.returncode == 2
    assert "exists: choose another --out, --force to replace it, or --resume" in result.stderr
    assert (out / "summary.json").read_text() == before


def test_resume_with_other_options_is_refused(quick_heap):
    out, _ = quick_heap
    (out / "summary.json").rename(out / "summary.json.kept")
    try:
        result = flexchain("heap", "--protocol", "lift", "--preset", "quick", "--chain-length", 4,
                           "--out", out, "--resume")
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
    (["--protocol", "funnel", "--aspect-ratio", 2], "the funnel has none"),
    (["--protocol", "funnel", "--base", "flat"], "--base sets the pour's base; the funnel forms"),
    (["--protocol", "funnel", "--lift-speed", 0.1], "--lift-speed sets the speed of the lift's "
                                                    "tube; the funnel rises"),
    (["--protocol", "cone"], "invalid choice: 'cone' (choose from 'lift', 'pour', 'funnel')"),
    (["--beads", 5], "the case has 5 beads, fewer than one chain of 12"),
    (["--lift-speed", -1], "--lift-speed must lie in (0, 10] m/s, got -1.0"),
    (["--kn", 0], "--kn must be a positive stiffness (N/m), got 0.0"),
    (["--replicas", 0], "--replicas must be an integer >= 1, got 0"),
    (["--replicas", 2, "--prepare-only"], "--prepare-only prepares one run folder"),
])
def test_bad_heap_options_are_clear_errors(tmp_path, args, message):
    result = flexchain("heap", "--protocol", "lift", "--preset", "quick", "--out", tmp_path / "run",
                       *args)
    assert result.returncode == 2
    assert message in result.stderr


def test_bad_options_name_the_command_in_one_line(tmp_path):
    result = flexchain("heap", "--protocol", "lift", "--preset", "quick", "--out", tmp_path / "run",
                       "--aspect-ratio", 30)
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
            if preset.name in PRESET_TUBE_DIAMETERS:      # its beads fill its tube: H/D follows
                assert case.aspect_ratio == tube_aspect_ratio(
                    case.tube_diameter, case.n_beads, m) > 0
            else:
                assert case.aspect_ratio == preset.aspect_ratio(m) > 0


# --- what the heap shows of the chains, and the paths that a run takes besides the default ---

def test_chains_stand_taller_than_free_beads(quick_heap, tmp_path):
    """A physical signature of the links: from a column of the same aspect ratio and seed, the
    chains of 12 keep more of its height than free beads, which flow out into a low cone. A run
    that lost its links would not."""
    out, _ = quick_heap
    chains = json.loads((out / "summary.json").read_text())
    result = flexchain("heap", "--protocol", "lift", "--preset", "quick", "--chain-length", 1,
                       "--mu", 0.3, "--np", 2, "--aspect-ratio", chains["inputs"]["aspect_ratio"],
                       "--out", tmp_path / "beads")
    assert result.returncode == 0, result.stderr[-3000:]
    beads = json.loads((tmp_path / "beads" / "summary.json").read_text())
    assert beads["outputs"]["height_ratio"] < chains["outputs"]["height_ratio"]


def test_prepare_only_writes_a_folder_that_its_printed_line_runs(liggghts_binary, tmp_path):
    out = tmp_path / "prepared"
    result = flexchain("heap", "--protocol", "lift", "--preset", "quick", "--prepare-only",
                       "--out", out)
    assert result.returncode == 0, result.stderr
    # run.lock: the folder's lock file, held while a run writes it (free now)
    assert {p.name for p in out.iterdir()} == {"case.json", "chains.data",
                                               "deck.vars", "run.lock"}
    line = re.search(r"^  (cd .*)$", result.stdout, re.MULTILINE).group(1)
    ran = subprocess.run(["bash", "-c", line], capture_output=True, text=True, timeout=600)
    assert ran.returncode == 0 and "flexchain: finished" in ran.stdout, ran.stdout[-3000:]
    measure = re.search(r"^then measure: scripts/flexchain (repose .*)$", result.stdout,
                        re.MULTILINE).group(1)
    measured = flexchain(*measure.split())
    assert measured.returncode == 0, measured.stderr
    assert json.loads(measured.stdout)["n_beads"] == 720


@pytest.mark.parametrize("kn", [2e5, 5e3])
def test_kn_sets_every_stiffness_and_the_time_step(tmp_path, kn):
    out = tmp_path / "stiff"
    assert flexchain("heap", "--protocol", "lift", "--preset", "quick", "--kn", kn,
                     "--prepare-only", "--out", out).returncode == 0
    words = (out / "deck.vars").read_text().split()
    variables = dict(zip(words[1::3], words[2::3]))
    # dt = 0.2 sqrt(m / (2 k)) for a steel bead of 2 mm, to two digits
    mass = 7850.0 * math.pi * 0.002**3 / 6
    dt = float(f"{0.2 * math.sqrt(mass / (2 * kn)):.2g}")
    assert float(variables["kn"]) == float(variables["kt"]) == kn
    assert float(variables["dt"]) == dt
    # the settle is soft (1e4 N/m at its own time step) unless the case is softer still
    assert float(variables["settle_kn"]) == min(kn, 1e4)
    assert float(variables["settle_dt"]) == (dt if kn <= 1e4 else 8.1e-6)
    stored = json.loads((out / "case.json").read_text())["case"]["preset"]
    assert stored["kn"] == kn and stored["dt"] == dt


def test_the_settle_bound_adds_the_fall_of_the_fills_top_onto_the_column(tmp_path):
    """A tall column's loose fill is about three times its height, and its top falls freely:
    the settle's bound is the preset's time at rest after that fall, sqrt(2 h / g)."""
    out = tmp_path / "tall"
    assert flexchain("heap", "--protocol", "lift", "--preset", "quick", "-M", 12,
                     "--tube-diameter", 16, "--aspect-ratio", 12, "--prepare-only",
                     "--out", out).returncode == 0
    words = (out / "deck.vars").read_text().split()
    variables = dict(zip(words[1::3], words[2::3]))
    atoms = read_data_snapshot(out / "chains.data").atoms
    fill_top = float((atoms["z"] + atoms["radius"]).max())
    column = 2 * float(variables["cylinder_radius"]) * float(variables["target_aspect_ratio"])
    assert fill_top > 2 * column      # the builder's loose fill of a tall column
    assert float(variables["max_settle_time"]) == pytest.approx(
        0.4 + math.sqrt(2 * (fill_top - column) / 9.81), rel=1e-3)


def test_the_quick_pour_run_twice_gives_the_same_final_dump_byte_for_byte(liggghts_binary,
                                                                          tmp_path):
    """The runs are deterministic: the same case on the same code and ranks, in two folders,
    ends in the same final.dump (so results of one case that differ come from different code,
    docs/heaps.md, "Provenance")."""
    summaries, dumps = [], []
    for name in ("first", "second"):
        out = tmp_path / name
        result = flexchain("heap", "--preset", "quick", "--np", 2, "--out", out)
        assert result.returncode == 0, result.stderr[-3000:]
        summaries.append(json.loads((out / "summary.json").read_text()))
        dumps.append((out / "final.dump").read_bytes())
    assert summaries[0]["inputs"]["protocol"] == "pour" and len(dumps[0]) > 10000
    assert summaries[0]["code"] == summaries[1]["code"]
    assert dumps[0] == dumps[1]


def test_the_pour_lands_on_its_rough_base_and_is_measured_about_its_centre(liggghts_binary,
                                                                            tmp_path):
    out = tmp_path / "pour"
    # at the studies' mu: at the chains' calibrated mu a few chains of this small pour roll off
    # its disk (the `edge` regime), and this test is of the heap that stays on it
    result = flexchain("heap", "--protocol", "pour", "--preset", "quick", "--mu", 0.3, "--np", 2,
                       "--out", out)
    assert result.returncode == 0, result.stderr[-3000:]
    summary = json.loads((out / "summary.json").read_text())
    outputs = summary["outputs"]
    check_regime_fields(outputs, result.stdout, protocol="pour")
    prepared = json.loads((out / "case.json").read_text())["prepared"]
    base = prepared["geometry"]["base_radius"]
    atoms = read_snapshot(out / "final.dump").atoms
    glued, poured = atoms[atoms["mol"] == BASE_MOLECULE], atoms[atoms["mol"] != BASE_MOLECULE]
    assert len(glued) == prepared["n_base_beads"] > 0 and len(poured) == 720
    # the base's beads have not moved: at rest on the plate, inside the base's radius
    assert (glued[["vx", "vy", "vz"]] == 0).all().all()
    assert (glued["z"] == 0.001).all() and (np.hypot(glued["x"], glued["y"]) < base).all()
    # most beads land on the base and are the ones measured; a bead above its plane lies on the
    # base or overhangs its edge by less than a bead, held by its link to the bead behind
    on_base = poured[poured["z"] > 0.0]
    assert len(on_base) > 0.5 * len(poured) and outputs["n_beads"] == len(on_base)
    bead = 2 * on_base["radius"].max()
    assert (np.hypot(on_base["x"], on_base["y"]) < base + bead).all()
    # the heap is measured about the funnel's axis, from the top of the base's layer of beads
    assert np.hypot(*outputs["centre_m"]) < 0.1 * base and outputs["base_z_m"] == 0.002
    assert outputs["height_m"] > 3 * 0.002
    # the progress line gives its bound while the beads flow, then an estimate
    # (running/rest_eta.py), and the accuracy benchmark replays the pour's log
    progress = [line for line in result.stderr.splitlines() if line.startswith("flexchain heap:")]
    assert "ETA <= " in progress[0] and "ETA about " in progress[-1]
    replay = subprocess.run([sys.executable, str(REPO_ROOT / "benchmarks" / "eta_accuracy.py"),
                             str(out)], capture_output=True, text=True, timeout=120)
    assert replay.returncode == 0, replay.stderr
    row = replay.stdout.splitlines()[-1].split()
    assert int(row[3]) == summary["timings"]["steps"]
    assert all(re.fullmatch(r"-|-?\d+", value) for value in row[4:]) and row[-1] != "-"


def test_the_lab_full_preset_restarts_ten_times_between_dumps(tmp_path):
    """Its dumps are 10 s of simulated time apart (hours on a workstation); its restarts 1 s,
    so that a stopped run resumes from close to where it stopped."""
    out = tmp_path / "lab"
    assert flexchain("heap", "--preset", "lab-full", "-M", 12, "--aspect-ratio", 2,
                     "--prepare-only", "--out", out).returncode == 0
    words = (out / "deck.vars").read_text().split()
    variables = dict(zip(words[1::3], words[2::3]))
    assert float(variables["dump_time"]) == 10.0
    assert float(variables["restart_time"]) == 1.0
