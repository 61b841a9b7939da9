"""`flexchain analyse` and chain_statistics: against brute-force references on a real run, on
synthetic chains and lattices of known packing, and its errors."""
import json
import math
import re
import shutil

import numpy as np
import pandas as pd
import pytest

from analysis_reference import (chain_shapes, coordination, data_topology, flex_angles,
                                link_gaps, lattice_cone)
from conftest import flexchain
from repose_reference import dump_text
from flexchain_tools.measure.chain_statistics import core_packing, snapshot_statistics
from flexchain_tools.measure.dump import LinkSnapshot, read_links, read_snapshot
from flexchain_tools.measure.repose import measure_heap
from flexchain_tools.measure.run_folder import RunFolder
from flexchain_tools.model.presets import PRESETS

L0, THETA0 = 1e-3, 140.0                 # model.settings
DT = PRESETS["quick"].dt                 # the quick preset's time step
REQUIRED_COLUMNS = ["step", "time_s", "z_mean", "z_nc_mean", "z_nc_same_chain_mean",
                    "z_nc_other_chain_mean", "z_links_mean", "taut_fraction", "slack_fraction",
                    "touching_fraction", "at_stop_fraction", "core_packing_fraction"]


@pytest.fixture(scope="module")
def analysed(quick_run, tmp_path_factory):
    out = tmp_path_factory.mktemp("analysis")
    result = flexchain("analyse", quick_run, "--out", out)
    assert result.returncode == 0, result.stderr
    return out, result


# --- the statistics against independent references ----------------------------------------

def _statistics(run, step):
    atoms = read_snapshot(run / f"dump/heap.{step}.dump").atoms
    links = read_links(run / f"links/links.{step}.dump")
    return atoms, snapshot_statistics(atoms, links, L0, THETA0, step=step)


@pytest.mark.parametrize("which", ["settled", "lift", "rest"])
def test_statistics_match_brute_force_on_the_quick_run(quick_run, which):
    run = RunFolder.open(quick_run)
    phases = run.phases().set_index("phase")
    steps = run.steps()
    # the lift deck's first dump is the settled column: the experiment's step 0
    step = {"settled": steps[0],
            "lift": min(s for s in steps if s > phases.at["lift", "start_step"]),
            "rest": steps[-1]}[which]
    atoms, stats = _statistics(quick_run, step)
    bonds, angles = data_topology(quick_run / "chains.data")
    z_links, same, other = coordination(atoms, bonds)
    assert stats.beads["z_links"].tolist() == z_links.tolist()
    assert stats.beads["z_nc_same_chain"].tolist() == same.tolist()
    assert stats.beads["z_nc_other_chain"].tolist() == other.tolist()
    assert stats.summary["z_mean"] == pytest.approx((z_links + same + other).mean())
    assert stats.summary["z_nc_mean"] > 0.5      # the packing touches: not a trivial case
    gaps = link_gaps(atoms, bonds)
    for state, mask in (("taut", gaps >= L0), ("slack", (gaps > 0) & (gaps < L0)),
                        ("touching", gaps <= 0)):
        assert stats.summary[f"{state}_fraction"] == pytest.approx(mask.mean(), abs=1e-12)
    np.testing.assert_allclose(np.sort(stats.links["gap_m"]), np.sort(gaps), atol=1e-11)
    reference_angles = flex_angles(atoms, angles)
    np.testing.assert_allclose(np.sort(stats.angles["theta_deg"]), np.sort(reference_angles),
                               atol=1e-6)
    assert stats.summary["at_stop_fraction"] == pytest.approx(
        (reference_angles <= THETA0 + 0.5).mean())
    shapes = chain_shapes(atoms, bonds).set_index("mol")
    chains = stats.chains.set_index("mol").loc[shapes.index]
    np.testing.assert_allclose(chains["end_to_end_m"], shapes["end_to_end_m"], rtol=1e-9)
    np.testing.assert_allclose(chains["radius_of_gyration_m"], shapes["radius_of_gyration_m"],
                               rtol=1e-9)


def test_tension_is_the_pull_of_the_dumped_force(quick_run):
    step = RunFolder.open(quick_run).steps()[-1]
    _, stats = _statistics(quick_run, step)
    dumped = read_links(quick_run / f"links/links.{step}.dump").links
    np.testing.assert_array_equal(stats.links["tension_n"], -dumped["force"])
    taut = stats.links[stats.links["state"] == "taut"]
    touching = stats.links[stats.links["state"] == "touching"]
    assert (taut["tension_n"] > 0).all()             # a locked link pulls
    assert (touching["tension_n"] <= 0).all()        # touching linked beads push apart


def _links(pairs, dist, force=None):
    pairs = np.asarray(pairs)
    table = pd.DataFrame({"batom1": pairs[:, 0], "batom2": pairs[:, 1], "btype": 1,
                          "dist": dist, "eng": 0.0,
                          "force": np.zeros(len(pairs)) if force is None else force})
    return LinkSnapshot(0, np.zeros((3, 2)), table, "synthetic")


def _beads(points, mol, radius=1e-3):
    points = np.asarray(points, float)
    return pd.DataFrame({"mol": mol, "type": 1, "x": points[:, 0], "y": points[:, 1],
                         "z": points[:, 2], "radius": radius},
                        index=pd.RangeIndex(1, len(points) + 1, name="id"))


def _chain_with_angle(theta_deg, n=5, spacing=2.5e-3):
    """A planar zigzag of n beads whose every angle is theta_deg."""
    half = math.radians(theta_deg) / 2
    points = [(k * spacing * math.sin(half), (k % 2) * spacing * math.cos(half), 0.01)
              for k in range(n)]
    links = _links([(k, k + 1) for k in range(1, n)], [spacing] * (n - 1))
    return _beads(points, 1), links


@pytest.mark.parametrize("theta, at_stop", [(180.0, 0.0), (150.0, 0.0), (141.0, 0.0),
                                            (140.3, 1.0), (139.0, 1.0)])
def test_flex_angles_and_the_stop(theta, at_stop):
    atoms, links = _chain_with_angle(theta)
    stats = snapshot_statistics(atoms, links, L0, THETA0)
    np.testing.assert_allclose(stats.angles["theta_deg"], theta, atol=1e-9)
    assert stats.summary["n_angles"] == 3
    assert stats.summary["at_stop_fraction"] == at_stop


def test_a_straight_chain_has_the_textbook_shape():
    m, spacing = 12, 2.6e-3
    atoms = _beads([(k * spacing, 0.0, 0.01) for k in range(m)], 7)
    links = _links([(k, k + 1) for k in range(1, m)], [spacing] * (m - 1))
    chain = snapshot_statistics(atoms, links, L0, THETA0).chains.iloc[0]
    assert chain["mol"] == 7 and chain["n_beads"] == m
    assert chain["end_to_end_m"] == pytest.approx((m - 1) * spacing)
    assert chain["radius_of_gyration_m"] == pytest.approx(spacing * math.sqrt((m**2 - 1) / 12))


def test_contacts_split_by_chain_and_links_by_gap():
    # chain 1: beads 1-2-3 folded so that 1 and 3 touch (not linked); bead 4 (chain 2) touches 2;
    # bead 5 (chain 2, linked to 4) is far from every other bead.
    d = 2e-3
    points = [(0, 0, 0.01), (d * 0.999, 0, 0.01), (d * 0.4995, d * 0.999 * math.sqrt(3) / 2, 0.01),
              (d * 0.999, -d * 0.999, 0.01), (d * 0.999, -d * 0.999 - d - 0.5 * L0, 0.01)]
    atoms = _beads(points, [1, 1, 1, 2, 2])
    xyz = atoms[["x", "y", "z"]].to_numpy()
    pairs = [(1, 2), (2, 3), (4, 5)]
    dist = [np.linalg.norm(xyz[a - 1] - xyz[b - 1]) for a, b in pairs]
    stats = snapshot_statistics(atoms, _links(pairs, dist), L0, THETA0)
    beads = stats.beads
    assert beads["z_nc_same_chain"].tolist() == [1, 0, 1, 0, 0]
    assert beads["z_nc_other_chain"].tolist() == [0, 1, 0, 1, 0]
    assert beads["z_links"].tolist() == [1, 2, 1, 1, 1]
    assert stats.links["state"].tolist() == ["touching", "touching", "slack"]
    assert stats.links["gap_m"].iloc[2] == pytest.approx(0.5 * L0)
    assert stats.summary["n_contacts"] == 2


def test_free_beads_have_no_links_angles_or_length():
    atoms = _beads([(0, 0, 0.001), (0.0019, 0, 0.001), (0.01, 0, 0.001)], [1, 2, 3])
    empty = _links(np.zeros((0, 2), int), [])
    stats = snapshot_statistics(atoms, empty, L0, THETA0)
    assert stats.beads["z_links"].tolist() == [0, 0, 0]
    assert stats.beads["z_nc_other_chain"].tolist() == [1, 1, 0]
    assert stats.summary["n_links"] == 0 and math.isnan(stats.summary["taut_fraction"])
    assert stats.summary["n_angles"] == 0 and math.isnan(stats.summary["at_stop_fraction"])
    assert stats.chains["end_to_end_m"].tolist() == [0.0, 0.0, 0.0]
    assert stats.chains["radius_of_gyration_m"].tolist() == [0.0, 0.0, 0.0]


@pytest.mark.parametrize("kind, packing", [("sc", math.pi / 6),
                                           ("fcc", math.pi / (3 * math.sqrt(2)))])
def test_core_packing_of_lattice_cones(kind, packing):
    frame = lattice_cone(kind, 2e-3, 0.06, 30.0, seed=4)
    heap = measure_heap(frame, base_z=0.0)
    assert heap.regime == "pile", heap.reason
    core = core_packing(frame, heap)
    assert core["core_beads"] > 1000
    assert core["core_radius_m"] == pytest.approx(0.03, abs=2e-3)
    assert core["core_packing_fraction"] == pytest.approx(packing, rel=0.03)


# --- the command ----------------------------------------------------------------------------

def test_analyse_writes_one_row_per_dump(analysed, quick_run):
    out, result = analysed
    summary = pd.read_csv(out / "analysis.csv")
    assert set(REQUIRED_COLUMNS) <= set(summary.columns)
    steps = sorted(int(p.name.split(".")[1]) for p in (quick_run / "dump").glob("heap.*.dump"))
    assert summary["step"].tolist() == steps
    np.testing.assert_allclose(summary["time_s"], summary["step"] * DT)
    # every phase of the lift's experiment, in order (the dumps start at the settled column)
    phases = summary["phase"].tolist()
    assert [p for k, p in enumerate(phases) if k == 0 or phases[k - 1] != p] == \
        ["lift", "rest"]
    links = pd.read_csv(out / "links.csv")
    assert len(links) == summary["n_links"].sum() and (summary["n_links"] == 660).all()
    assert {"step", "batom1", "batom2", "mol", "gap_m", "state", "tension_n", "z_m"} <= \
        set(links.columns)
    chains = pd.read_csv(out / "chains.csv")
    assert len(chains) == 60 * len(summary)
    at_rest = summary.iloc[-1]
    assert at_rest["z_links_mean"] == pytest.approx(2 * 660 / 720)
    assert 0.3 < at_rest["core_packing_fraction"] < 0.7
    for name in ("histograms.png", "time_series.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "wrote" in result.stdout


def test_phases_come_from_the_log(quick_run):
    # The settle runs before the experiment, on a step count of its own; the lift starts the
    # experiment at step 0.
    log = (quick_run / "log.liggghts").read_text()
    assert re.search(r"^flexchain: settle at rest at step \d+", log, re.M)
    lift = int(re.search(r"^flexchain: lift by \S+ m in (\d+) steps", log, re.M).group(1))
    finished = int(re.search(r"^flexchain: finished at step (\d+)", log, re.M).group(1))
    phases = RunFolder.open(quick_run).phases()
    # the lift ends when the tube has cleared the material, at most after its planned steps
    lift_end = phases.values.tolist()[0][2]
    assert 0 < lift_end <= lift
    cleared = float(re.search(r"^flexchain: lift over after (\S+) m", log, re.M).group(1))
    preset = json.loads((quick_run / "case.json").read_text())["case"]["preset"]
    assert lift_end * preset["dt"] * preset["lift_speed"] == pytest.approx(cleared, rel=1e-9)
    assert phases.values.tolist() == [["lift", 0, lift_end], ["rest", lift_end, finished]]


def test_analyse_a_single_dump_and_the_final_state(quick_run, tmp_path):
    result = flexchain("analyse", quick_run / "final.dump", "--out", tmp_path / "final")
    assert result.returncode == 0, result.stderr
    final = pd.read_csv(tmp_path / "final" / "analysis.csv")
    assert len(final) == 1 and final["phase"].iloc[0] == "rest"
    # the default folder, next to the run's files
    copy = tmp_path / "run"
    shutil.copytree(quick_run, copy)
    step = RunFolder.open(copy).steps()[3]
    result = flexchain("analyse", copy / f"dump/heap.{step}.dump")
    assert result.returncode == 0, result.stderr
    assert pd.read_csv(copy / f"analysis-heap.{step}" / "analysis.csv")["step"].tolist() == [step]


def _one_line_error(result, *pieces):
    assert result.returncode == 2, result.stdout + result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    for piece in pieces:
        assert piece in lines[0]
    return lines[0]


def test_a_folder_that_is_no_run_is_a_clear_error(tmp_path):
    (tmp_path / "dump").mkdir()
    _one_line_error(flexchain("analyse", tmp_path), str(tmp_path / "case.json"),
                    "is not a heap run folder")
    _one_line_error(flexchain("vtp", tmp_path), str(tmp_path / "case.json"))
    _one_line_error(flexchain("analyse", tmp_path / "nothing"), "does not exist")


def test_a_dump_without_the_columns_is_a_clear_error(quick_run, tmp_path):
    copy = tmp_path / "run"
    shutil.copytree(quick_run, copy)
    step = RunFolder.open(copy).steps()[-1]
    dump = copy / f"dump/heap.{step}.dump"
    atoms = read_snapshot(dump).atoms
    dump.write_text(dump_text({step: atoms[["x", "y", "z"]]}, columns=["id", "x", "y", "z"]))
    _one_line_error(flexchain("analyse", dump), str(dump), "mol", "radius")


def test_a_missing_or_old_links_dump_is_a_clear_error(quick_run, tmp_path):
    copy = tmp_path / "run"
    shutil.copytree(quick_run, copy)
    steps = RunFolder.open(copy).steps()
    missing = copy / f"links/links.{steps[2]}.dump"
    missing.unlink()
    _one_line_error(flexchain("analyse", copy), str(missing), "is missing")
    _one_line_error(flexchain("vtp", copy), str(missing), "is missing")
    # a links dump of the layout before the bead ids
    old = copy / f"links/links.{steps[1]}.dump"
    links = read_links(old).links
    lines = old.read_text().splitlines()[:8] + ["ITEM: LINKS index c_links[1] c_links[2] "
                                                "c_links[3]"]
    lines += [f"{k + 1} {d:.10g} {e:g} {f:g}" for k, (d, e, f)
              in enumerate(links[["dist", "eng", "force"]].to_numpy())]
    old.write_text("\n".join(lines) + "\n")
    _one_line_error(flexchain("analyse", copy / f"dump/heap.{steps[1]}.dump"), str(old),
                    "has no bead ids", "needs them")


def test_a_bad_stop_tolerance_is_refused(quick_run):
    _one_line_error(flexchain("analyse", quick_run, "--stop-tolerance", "-1"),
                    "--stop-tolerance must lie in [0, 40] degrees, got -1.0")
