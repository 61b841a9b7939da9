"""`heap --protocol funnel`, the lab's funnel: its geometry, the heap's top that its rise
follows (inputs/funnel_heap.in, on a hand-made state), a small real run that ends in a pile with
the tip kept about 2 cm above the top, the same run again byte for byte, and a run stopped
mid-way that --resume continues from its restart with the funnel where it was."""
import json
import math
import os
import re
import shutil

import numpy as np
import pandas as pd
import pytest

from conftest import flexchain
from flexchain_tools.core.checkout import INPUTS
from flexchain_tools.measure.dump import read_snapshot
from flexchain_tools.model.chain_builder import Cylinder, ChainSet, write_data_file
from flexchain_tools.model.heap_case import (FUNNEL_MOUTH_DIAMETER, FUNNEL_RISE_STEP,
                                             FUNNEL_SLOPE_DEG, FUNNEL_TIP_GAP, FunnelGeometry,
                                             make_case)
from flexchain_tools.running.deck_runner import resume_points
from flexchain_tools.running.liggghts import run_liggghts
from flexchain_tools.running.run_log import thermo_tables

# A few hundred beads, quick preset, at 1e4 N/m (the default preset's stiffness and its time
# step, three times fewer steps than the quick preset's 1e5 N/m): about 0.45 s of flow and rest.
CASE = ["--protocol", "funnel", "--preset", "quick", "--chain-length", 12, "--mu", 0.3,
        "--beads", 720, "--kn", 1e4, "--np", 2]
D0 = 0.002


def run_funnel(out, *extra):
    result = flexchain("heap", *CASE, "--out", out, *extra)
    assert result.returncode == 0, result.stderr[-3000:]
    return json.loads((out / "summary.json").read_text()), result


def thermo(folder) -> pd.DataFrame:
    """The thermo rows of every log of a run folder, in order, one per step."""
    logs = [folder / "log.liggghts", *sorted(folder.glob("log.resume*.liggghts"))]
    tables = [t for log in logs for t in thermo_tables(log.read_text())]
    return pd.concat(tables, ignore_index=True).drop_duplicates("Step", keep="last")


@pytest.fixture(scope="module")
def funnel_heap(liggghts_binary, tmp_path_factory):
    out = tmp_path_factory.mktemp("funnel") / "heap"
    summary, result = run_funnel(out)
    return out, summary, result


# --- the geometry ---------------------------------------------------------------------------

def stl_triangles(path) -> np.ndarray:
    rows = [line.split()[1:] for line in path.read_text().splitlines()
            if line.strip().startswith("vertex")]
    return np.array(rows, dtype=float).reshape(-1, 3, 3)


@pytest.mark.parametrize("n_beads", [720, 3228, 9600])
def test_the_funnel_has_the_labs_mouth_and_starts_2_cm_above_the_plate(n_beads):
    geometry = FunnelGeometry.of(make_case("funnel", 12, 0.3, beads=n_beads))
    assert FUNNEL_MOUTH_DIAMETER == 0.015 and FUNNEL_TIP_GAP == 0.02
    assert 2 * geometry.mouth_radius == pytest.approx(0.015, abs=1e-15)
    assert geometry.tip_z == 0.02
    # a 60-degree cone from the mouth up to the hopper, which is wider than the mouth
    assert geometry.hopper_radius >= geometry.mouth_radius + 2 * D0
    slope = math.degrees(math.atan2(geometry.funnel_top - geometry.tip_z,
                                    geometry.hopper_radius - geometry.mouth_radius))
    assert slope == pytest.approx(FUNNEL_SLOPE_DEG)
    assert geometry.max_rise > 0


def test_the_prepared_meshes_are_that_funnel(tmp_path):
    out = tmp_path / "prepared"
    result = flexchain("heap", *CASE, "--prepare-only", "--out", out)
    assert result.returncode == 0, result.stderr
    assert "in.heap_funnel" in result.stdout
    prepared = json.loads((out / "case.json").read_text())["prepared"]
    geometry = prepared["geometry"]
    funnel, hopper = stl_triangles(out / "funnel.stl"), stl_triangles(out / "hopper.stl")
    radius = np.hypot(funnel[..., 0], funnel[..., 1])
    lowest = funnel[..., 2] == funnel[..., 2].min()
    # the mouth: the funnel's lowest ring, 15 mm across, 2 cm above the plate
    assert funnel[..., 2].min() == pytest.approx(0.02, abs=1e-12)
    np.testing.assert_allclose(2 * radius[lowest], 0.015, rtol=1e-12)
    # every vertex on the 60-degree cone that widens from there
    cone = 0.0075 + (funnel[..., 2] - 0.02) / math.tan(math.radians(FUNNEL_SLOPE_DEG))
    np.testing.assert_allclose(radius, cone, rtol=1e-12)
    assert funnel[..., 2].max() == pytest.approx(geometry["funnel_top"], abs=1e-12)
    # the hopper stands on the funnel, with the chains in it
    assert hopper[..., 2].min() == pytest.approx(geometry["funnel_top"], abs=1e-12)
    np.testing.assert_allclose(np.hypot(hopper[..., 0], hopper[..., 1]),
                               geometry["hopper_radius"], rtol=1e-12)
    variables = prepared["variables"]
    assert float(variables["tip_z"]) == 0.02 and float(variables["tip_gap"]) == 0.02
    # no disk, no rough base: the heap forms on the plate
    assert not (out / "disk.stl").exists() and prepared["n_base_beads"] == 0


# --- the heap's top, on a state made by hand ---------------------------------------------------

# Chains of two beads, at rest unless moved. Beads of two chains side by side touch (centres
# 1.99 mm apart); the two beads of a chain lie 2.5 mm apart (not touching), but for chain 12,
# whose beads touch each other only.
TIP = 0.02
CHAINS = {
    # a layer on the plate: chains 1 and 2 touch
    1: [(0.0, 0.0, 0.001), (0.0025, 0.0, 0.001)], 2: [(0.0, 0.00199, 0.001), (0.0025, 0.00199, 0.001)],
    # a higher part of the heap, top at 5 mm: chains 3 and 4 touch
    3: [(0.01, 0.0, 0.004), (0.0125, 0.0, 0.004)], 4: [(0.01, 0.00199, 0.004), (0.0125, 0.00199, 0.004)],
    # a falling clump, touching, top at 7 mm: chains 5 and 6 (moved at -0.5 m/s)
    5: [(-0.01, 0.0, 0.006), (-0.0125, 0.0, 0.006)], 6: [(-0.01, 0.00199, 0.006), (-0.0125, 0.00199, 0.006)],
    # a cluster at rest 1.05 cm below the tip, top at 10.5 mm: chains 7 and 8 touch
    7: [(0.0, -0.01, 0.0095), (0.0025, -0.01, 0.0095)], 8: [(0.0, -0.00801, 0.0095), (0.0025, -0.00801, 0.0095)],
    # two chains in the funnel, above the tip
    9: [(0.0, 0.0, 0.025), (0.0025, 0.0, 0.025)], 10: [(0.0, 0.00199, 0.025), (0.0025, 0.00199, 0.025)],
    # a chain alone in the air, at rest, top at 9 mm (the end of a chain that hangs)
    11: [(0.01, -0.01, 0.008), (0.0125, -0.01, 0.008)],
    # a chain whose beads touch each other only, top at 9.5 mm
    12: [(-0.01, -0.01, 0.0085), (-0.00801, -0.01, 0.0085)],
}

TOP_DECK = f"""
variable       from_restart index 0
variable       data_file index chains.data
include        {INPUTS}/heap_start.in
include        {INPUTS}/model.settings
variable       tip equal {TIP}
variable       tip_gap index {FUNNEL_TIP_GAP}
variable       top_speed index 0.1
include        {INPUTS}/funnel_heap.in
group          falling molecule 5 6
group          raised molecule 3 4
velocity       falling set 0.0 0.0 -0.5
variable       hanging equal c_judged[2]
thermo_style   custom step c_heap_top c_in_funnel v_hanging
thermo_modify  format float %.10g
run            0
velocity       raised set 0.2 0.0 0.0
run            0
"""


def test_the_heaps_top_is_the_highest_slow_bead_that_touches_another_out_of_the_funnel(run_deck,
                                                                                       tmp_path):
    positions = np.array([CHAINS[k] for k in sorted(CHAINS)])
    chains = ChainSet(positions, D0, 7850.0, 0.0005, 0.001, 140.0, Cylinder(0.03, 0.03),
                      0.03, 0.3, 1)
    (tmp_path / "run").mkdir()
    write_data_file(chains, tmp_path / "run" / "chains.data",
                    domain=[[-0.03, 0.03], [-0.03, 0.03], [-0.005, 0.04]])
    run = run_deck(TOP_DECK, inputs=INPUTS, kn=1e4, kt=1e4, dt=8.1e-6)
    first, second = (table.iloc[-1] for table in run.thermo)
    # out of the funnel, slow, touching another chain's bead: the top of chains 3 and 4; not the
    # falling clump, the cluster right below the mouth, the lone or self-touching chains
    assert first["heap_top"] == pytest.approx(0.005, abs=1e-12)
    assert first["in_funne"] == 4
    # the rest check leaves out the beads that hang free: chains 11 and 12
    assert first["hanging"] == 4
    # chains 3 and 4 moving: the layer on the plate is the top
    assert second["heap_top"] == pytest.approx(0.002, abs=1e-12)


# --- a small real run ---------------------------------------------------------------------------

def test_the_small_funnel_run_empties_into_a_pile_on_the_plate(funnel_heap):
    out, summary, result = funnel_heap
    assert summary["status"] == "complete" and summary["inputs"]["protocol"] == "funnel"
    assert summary["inputs"]["base"] is None and summary["inputs"]["aspect_ratio"] is None
    outputs = summary["outputs"]
    assert outputs["funnel_state"] == "empty" and outputs["n_beads_in_funnel"] == 0
    assert outputs["n_beads_held"] == 0 and outputs["n_beads"] == 720
    assert "funnel: empty at t = " in result.stdout
    assert outputs["regime"] == "pile", outputs["regime_reason"]
    assert f"pile: angle of repose {outputs['angle_of_repose_deg']:.1f} +- " in result.stdout
    # measured on the plate, which has no edge
    assert outputs["base_z_m"] == 0.0 and outputs["disk_radius_m"] is None
    assert outputs["n_beads_lost"] is None
    assert "beads lost over its edge" not in result.stdout
    assert outputs["height_m"] > 5 * D0
    # every bead lies on the plate or on other beads: none held above the tip, none below z = 0
    atoms = read_snapshot(out / "final.dump").atoms
    assert atoms["z"].min() > 0.0 and atoms["z"].max() < outputs["funnel_tip_m"]
    log = (out / "log.liggghts").read_text()
    assert re.search(r"^flexchain: funnel at rest at step \d+", log, re.MULTILINE)
    for name in ("final.dump", "final.restart", "heap.png", "profile.csv", "chains.pvd"):
        assert (out / name).is_file(), name


def test_the_tip_stays_about_2_cm_above_the_heaps_top(funnel_heap):
    out, summary, _ = funnel_heap
    rows = thermo(out)
    tip, top, held = rows["tip"].to_numpy(), rows["heap_top"].to_numpy(), rows["in_funne"]
    assert tip[0] == 0.02 and (np.diff(tip) >= 0).all()           # it never goes down
    rises = re.findall(r"^flexchain: funnel rose (\S+) m", (out / "log.liggghts").read_text(),
                       re.MULTILINE)
    assert len(rises) >= 2 and all(float(r) >= FUNNEL_RISE_STEP for r in rises)
    risen = summary["outputs"]["funnel_risen_m"]
    assert risen == pytest.approx(sum(map(float, rises)), abs=1e-12)
    assert tip[-1] == pytest.approx(0.02 + risen, abs=1e-9)
    # the heap grew by more than a bead's height above the tolerance: without the rise the gap
    # would have shrunk to 2 cm minus the heap's height
    assert top[-1] > 0.008
    # While the heap grows (a top found, beads still in the funnel), the tip is within a few mm
    # of 2 cm above the top: the rule keeps it at 2 cm +- 1 mm, and the heap's top rises by up
    # to 10 cm/s here, so it lags by the time of a check and a rise (0.05 s).
    gap = (tip - top)[(top > 0) & (held > 0)]
    assert len(gap) > 20
    assert 0.012 < np.median(gap) < 0.021 and np.quantile(gap, 0.1) > 0.012
    assert gap.min() > 0.009 and gap.max() < 0.0215
    # at rest: the tip within the rule's band above the final top, or above it (the top settles)
    assert 0.019 - 0.003 < tip[-1] - top[-1] < 0.0235


def test_the_same_funnel_run_twice_gives_the_same_final_dump(funnel_heap, tmp_path):
    """Deterministic, as the pour: the same case on the same code and ranks."""
    out, summary, _ = funnel_heap
    again, _ = run_funnel(tmp_path / "again")
    assert again["code"] == summary["code"]
    assert (tmp_path / "again" / "final.dump").read_bytes() == (out / "final.dump").read_bytes()


def test_resume_continues_the_funnel_where_it_stood(funnel_heap, tmp_path, liggghts_binary):
    """A run stopped mid-way (its deck cut off after 0.1 s of checks, as the heap begins to grow)
    leaves its periodic restarts; --resume continues from the newest with the funnel where it
    was, and the funnel rises on."""
    _, whole, _ = funnel_heap
    out = tmp_path / "stopped"
    assert flexchain("heap", *CASE, "--prepare-only", "--out", out).returncode == 0
    prepared = json.loads((out / "case.json").read_text())["prepared"]
    run_liggghts(INPUTS / "in.heap_funnel", out, nprocs=2,
                 variables={**prepared["variables"], "max_funnel_time": 0.1},
                 binary=liggghts_binary, timeout=600)
    (out / "final.restart").unlink()
    stopped = thermo(out)
    points = resume_points(out, "funnel")
    assert [p.name for _, p in points] and all(phase == 1 for phase, _ in points)
    newest = points[0][1]
    summary, _ = run_funnel(out, "--resume")
    resumed_log = (out / "log.resume1.liggghts").read_text()
    assert f"read_restart restart/{newest.name}" in resumed_log
    resumed = thermo_tables(resumed_log)[0].iloc[0]
    before = stopped.set_index("Step").loc[resumed["Step"]]
    assert resumed["tip"] == pytest.approx(before["tip"], abs=1e-12) and resumed["tip"] > 0.02
    # it rose on after the resume, from where it stood
    assert "flexchain: funnel rose" in resumed_log
    assert summary["outputs"]["funnel_tip_m"] > resumed["tip"]
    assert summary["outputs"]["funnel_state"] == "empty"
    assert summary["inputs"] == whole["inputs"]


def test_resume_points_of_the_funnel_are_its_two_periodic_restarts_newest_first(tmp_path):
    restart = tmp_path / "restart"
    restart.mkdir()
    for name, mtime in [("funnel.a.restart", 200), ("funnel.b.restart", 300),
                        ("pour.a.restart", 400), ("settled.restart", 500)]:
        (restart / name).write_text("x")
        os.utime(restart / name, (mtime, mtime))
    assert resume_points(tmp_path, "funnel") == [(1, restart / "funnel.b.restart"),
                                                 (1, restart / "funnel.a.restart")]
    shutil.rmtree(restart)
    assert resume_points(tmp_path, "funnel") == []
