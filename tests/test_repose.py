"""The angle-of-repose measurement, the dump reader and the `repose` command."""
import json
import math

import numpy as np
import pandas as pd
import pytest

from flexchain_tools.cli import main
from flexchain_tools.measure.dump import DumpError, dump_steps, read_snapshot
from flexchain_tools.measure.repose import (COLUMN, EDGE, LAYER, PARTIAL, PILE, HeapCriteria,
                                            ShapeFeatures, classify_regime, measure_heap,
                                            surface_profile)
from repose_reference import (DIAMETER, cone, cut_at_edge, cylinder_fill, dump_text, frustum,
                              with_toe_layer)


@pytest.mark.parametrize("angle", [15, 20, 25, 30, 40, 50, 60])
@pytest.mark.parametrize("seed", [1, 2])
def test_synthetic_cones_give_their_angle_within_one_degree(angle, seed):
    radius = 0.05
    frame = cone(angle, radius, seed=seed)
    m = measure_heap(frame)
    assert m.regime == PILE, m.reason
    assert m.angle_deg == pytest.approx(angle, abs=1.0)
    assert 0 < m.angle_std_deg < 2.0
    assert m.n_beads == len(frame)
    # The pile's top: the cone's apex plus a bead radius, less up to a bead of roughness.
    apex = radius * math.tan(math.radians(angle)) + DIAMETER
    assert apex - 2.5 * DIAMETER < m.height_m <= apex + 1e-9
    assert m.base_radius_m == pytest.approx(radius, abs=1.5 * DIAMETER)
    assert m.to_dict()["n_sectors_fitted"] >= 6


def test_an_off_centre_cone_is_found_and_measured():
    frame = cone(35, 0.05, centre=(0.03, -0.02), seed=3)
    m = measure_heap(frame)
    assert m.centre == pytest.approx((0.03, -0.02), abs=DIAMETER)
    assert m.angle_deg == pytest.approx(35, abs=1.0)


def test_the_fit_leaves_out_the_cap_and_the_toe():
    m = measure_heap(cone(30, 0.05, seed=4))
    flank = m.profile[m.profile["flank"]]
    height = m.height_m
    assert flank["z_m"].min() >= 0.2 * height and flank["z_m"].max() < 0.8 * height
    # nearly every bin between the two levels, outside the cap, is used
    between = m.profile[(m.profile["z_m"] >= 0.25 * height) & (m.profile["z_m"] < 0.75 * height)]
    assert between["flank"].mean() > 0.9


def test_the_profile_is_the_highest_bead_of_each_column():
    frame = pd.DataFrame({"x": [0.0101, 0.0102, 0.0301], "y": [0.0001, 0.0002, 0.0001],
                          "z": [0.001, 0.005, 0.002], "radius": 0.001})
    profile = surface_profile(frame, (0.0, 0.0), n_sectors=4, bin_width=0.002,
                              column_width=0.004)
    assert list(profile["bin"]) == [5, 15]
    assert profile["z_m"].tolist() == pytest.approx([0.006, 0.003])
    assert profile["r_m"].tolist() == pytest.approx([math.hypot(0.0102, 0.0002),
                                                     math.hypot(0.0301, 0.0001)])


@pytest.mark.parametrize("radius, height, kind", [
    (0.05, 0.012, "flat layer"),     # six beads deep, wide
    (0.05, 0.004, "flat layer"),     # two beads deep
    (0.010, 0.05, "standing column"),
    (0.016, 0.08, "standing column"),
])
def test_flat_layers_and_standing_columns_are_not_piles(radius, height, kind):
    m = measure_heap(cylinder_fill(radius, height, seed=5))
    assert m.regime == (LAYER if kind == "flat layer" else COLUMN)
    assert kind in m.reason
    summary = m.to_dict()
    assert summary["regime"] == m.regime and summary["regime_reason"] == m.reason
    assert summary["angle_of_repose_deg"] is None and summary["angle_std_deg"] is None


@pytest.mark.parametrize("angle", [30, 50])
@pytest.mark.parametrize("top", [0.0, 0.1, 0.2])
def test_cones_and_frusta_with_a_small_top_are_piles(angle, top):
    m = measure_heap(frustum(angle, 0.05, top * 0.05, seed=7))
    assert m.regime == PILE, m.reason
    assert m.features.plateau_ratio <= HeapCriteria().max_pile_plateau
    assert m.angle_deg == pytest.approx(angle, abs=1.5)


@pytest.mark.parametrize("angle", [30, 50])
@pytest.mark.parametrize("top", [0.35, 0.45])
def test_frusta_with_a_wide_top_are_partial_and_give_no_angle(angle, top):
    m = measure_heap(frustum(angle, 0.05, top * 0.05, seed=7))
    assert m.regime == PARTIAL and "flat top" in m.reason
    assert m.angle_deg is None
    # the flank slope is still measured, and said to be no angle of repose
    summary = m.to_dict()
    assert summary["flank_slope_deg"] == pytest.approx(angle, abs=1.5)
    assert summary["angle_of_repose_deg"] is None
    assert "not an angle of repose" in summary["flank_slope_note"]


def test_the_height_ratio_tells_a_standing_column_from_a_slumped_one():
    # a frustum whose flat top covers 0.65 of its footprint: it is a column if it kept its
    # settled height, a slumped column (partial) if it lost a third of it
    shape = frustum(50, 0.05, 0.025, seed=8)
    height = measure_heap(shape).height_m
    assert measure_heap(shape).regime == PARTIAL              # unknown height: shape alone
    standing = measure_heap(shape, settled_height=height)
    assert standing.regime == COLUMN and standing.features.height_ratio == pytest.approx(1.0)
    slumped = measure_heap(shape, settled_height=1.5 * height)
    assert slumped.regime == PARTIAL
    assert slumped.to_dict()["height_ratio"] == pytest.approx(2 / 3)
    # a column that sank to 0.7 of its height with its walls upright did not stand
    column = cylinder_fill(0.010, 0.05, seed=5)
    sunk = measure_heap(column, settled_height=measure_heap(column).height_m / 0.7)
    assert sunk.regime == PARTIAL and "slumped column" in sunk.reason


def test_a_column_with_a_few_spilled_beads_is_still_a_column():
    column = cylinder_fill(0.012, 0.06, seed=6)
    rng = np.random.default_rng(6)
    r = rng.uniform(0.014, 0.04, 80)
    phi = rng.uniform(0, 2 * math.pi, 80)
    spill = pd.DataFrame({"x": r * np.cos(phi), "y": r * np.sin(phi), "z": DIAMETER / 2,
                          "radius": DIAMETER / 2, "mol": 0, "type": 1})
    frame = pd.concat([column, spill], ignore_index=True)
    m = measure_heap(frame)
    assert m.regime == COLUMN and "standing column" in m.reason


def test_too_few_beads_are_no_pile():
    m = measure_heap(cone(30, 0.008, seed=1))
    assert m.regime == LAYER and "too few beads" in m.reason


@pytest.mark.parametrize("layers", [1, 2])
def test_a_cone_with_a_toe_layer_on_a_wide_base_is_a_free_pile(layers):
    frame = with_toe_layer(cone(30, 0.045, seed=5), 0.055, layers, seed=6)
    m = measure_heap(frame, base_z=0.0, disk_radius=0.06, n_lost=0)
    assert m.regime == PILE, m.reason
    assert m.angle_deg == pytest.approx(30, abs=1.0)
    # the footprint is the cone's (its surface above the toe level), not the toe layer's
    assert m.footprint_radius_m < 0.045 < m.footprint_reach_m + 0.01 < 0.055
    result = m.to_dict()
    assert result["disk_radius_m"] == 0.06 and result["n_beads_lost"] == 0
    assert result["edge_clearance_diameters"] == pytest.approx(
        (0.06 - m.footprint_reach_m) / DIAMETER)


def test_a_cone_cut_off_by_the_base_edge_is_held_by_it():
    whole = cone(30, 0.05, seed=7)
    frame = cut_at_edge(whole, 0.04)
    m = measure_heap(frame, base_z=0.0, disk_radius=0.04)
    assert m.regime == EDGE and "its footprint comes within" in m.reason, m.reason
    assert m.angle_deg is None and m.flank_slope_deg == pytest.approx(30, abs=1.5)
    assert 0.04 - 2 * DIAMETER < m.footprint_reach_m <= 0.04
    lost = len(whole) - len(frame)
    counted = measure_heap(frame, base_z=0.0, disk_radius=0.04, n_lost=lost)
    assert counted.regime == EDGE and "of the beads fell over it" in counted.reason
    assert counted.features.lost_fraction == pytest.approx(lost / len(whole))
    # a method that measures heaps held by their base (a fixed-base heap) takes its angle
    fixed = measure_heap(frame, base_z=0.0, disk_radius=0.04, n_lost=lost,
                         criteria=HeapCriteria(fixed_base=True))
    assert fixed.regime == PILE and fixed.angle_deg == pytest.approx(30, abs=1.5)


def test_a_spread_three_beads_high_over_80_mm_is_a_layer():
    frame = cylinder_fill(0.08, 2 * DIAMETER, seed=9)
    m = measure_heap(frame, base_z=0.0, disk_radius=0.1, n_lost=0)
    assert m.regime == LAYER and "3.0 bead diameters high, below 5" in m.reason, m.reason
    assert m.angle_deg is None


def features(**changes):
    """The features of a measured cone of 30 deg, with `changes`."""
    base = dict(n_beads=5000, height_diameters=15.0, plateau_ratio=0.3, slenderness=0.75,
                n_sectors=8, n_sectors_fitted=8, flank_slope_deg=30.0, height_ratio=None)
    return ShapeFeatures(**{**base, **changes})


# The real shapes the thresholds were chosen from (docs/repose.md, "Regimes")
@pytest.mark.parametrize("shape, regime", [
    # a clean cone of single beads: 8 of 8 sectors, 30.3 deg
    (features(plateau_ratio=0.37, flank_slope_deg=30.3, height_ratio=0.5), PILE),
    # a tall column of M = 12 collapsed into a rough mound
    (features(plateau_ratio=0.38, n_sectors_fitted=7, flank_slope_deg=39.0, height_ratio=0.15),
     PILE),
    # the slumped M = 12 column of the default case (flat top)
    (features(plateau_ratio=0.52, slenderness=1.17, flank_slope_deg=50.1, height_ratio=0.77),
     PARTIAL),
    (features(plateau_ratio=0.52, slenderness=1.17, flank_slope_deg=50.1), PARTIAL),
    # a standing M = 24 column (plateau 0.66 measured; the slenderness and height ratio are
    # those of a standing column of H/D 1)
    (features(plateau_ratio=0.66, slenderness=1.9, flank_slope_deg=60.0, height_ratio=1.05),
     COLUMN),
    (features(plateau_ratio=0.66, slenderness=1.9, n_sectors_fitted=3, flank_slope_deg=None),
     COLUMN),
    # M = 12 and M = 24 columns that sank to half their height with upright walls (quick
    # preset, H/D 3.3 and 3.9)
    (features(plateau_ratio=0.67, slenderness=2.2, n_sectors_fitted=2, flank_slope_deg=None,
              height_ratio=0.51), PARTIAL),
    (features(plateau_ratio=0.63, slenderness=2.33, n_sectors_fitted=0, flank_slope_deg=None,
              height_ratio=0.49), PARTIAL),
    # single beads poured onto a bare disk of 40 mm: a spread 3.4 beads high, 47% lost
    (features(height_diameters=3.4, plateau_ratio=0.1, slenderness=0.17, flank_slope_deg=5.7,
              lost_fraction=0.47, edge_clearance_diameters=0.5), LAYER),
    # M = 12 poured onto the same disk: a cone whose toe reaches the rim, 9% lost
    (features(height_diameters=14.0, flank_slope_deg=41.7, lost_fraction=0.09,
              edge_clearance_diameters=0.5), EDGE),
    # single beads poured onto the rough base of 62.8 mm: 7.6 beads high, 0.4% lost
    (features(height_diameters=7.6, flank_slope_deg=17.2, lost_fraction=0.004,
              edge_clearance_diameters=6.0), PILE),
    # a low cone of 720 single beads (quick preset, H/D 1.0)
    (features(plateau_ratio=0.05, slenderness=0.36, flank_slope_deg=15.0, height_ratio=0.50),
     PILE),
])
def test_the_real_shapes_get_their_regime(shape, regime):
    assert classify_regime(shape)[0] == regime


@pytest.mark.parametrize("changes, regime, words", [
    ({}, PILE, ""),
    ({"n_beads": 49}, LAYER, "too few beads for a heap (49 < 50)"),
    ({"height_diameters": 4.9}, LAYER, "4.9 bead diameters high, below 5"),
    ({"lost_fraction": 0.0101}, EDGE, "1.0% of the beads fell over it (more than 1%)"),
    ({"lost_fraction": 0.01}, PILE, ""),
    ({"edge_clearance_diameters": 1.9}, EDGE, "within 1.9 bead diameters of it (less than 2)"),
    ({"edge_clearance_diameters": 2.0}, PILE, ""),
    ({"plateau_ratio": 0.46}, PARTIAL, "flat top spans 0.46 of its footprint radius (above 0.45)"),
    ({"plateau_ratio": 0.6, "height_ratio": 0.9}, COLUMN, "0.90 of its settled height"),
    ({"plateau_ratio": 0.6, "height_ratio": 0.89}, PARTIAL, "below 0.9"),
    ({"plateau_ratio": 0.6, "slenderness": 0.49}, LAYER, "below 0.5"),
    ({"flank_slope_deg": 81.0}, COLUMN, "walls: the flank is 81 deg steep, above 80"),
    ({"n_sectors_fitted": 3, "flank_slope_deg": None}, COLUMN, "only 3 of 8 sectors"),
    ({"n_sectors_fitted": 3, "flank_slope_deg": None, "slenderness": 0.3}, LAYER, "flat layer"),
])
def test_each_threshold_decides_where_it_is_documented(changes, regime, words):
    got, reason = classify_regime(features(**changes))
    assert got == regime and words in reason


def test_the_thresholds_are_parameters():
    shape = features(plateau_ratio=0.5)
    assert classify_regime(shape)[0] == PARTIAL
    assert classify_regime(shape, HeapCriteria(max_pile_plateau=0.55))[0] == PILE
    held = features(lost_fraction=0.2, edge_clearance_diameters=0.0)
    assert classify_regime(held)[0] == EDGE
    assert classify_regime(held, HeapCriteria(fixed_base=True))[0] == PILE


# --- the dump reader ---------------------------------------------------------------------------

def write(tmp_path, text, name="dump.heap"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_dump_gives_the_last_or_the_chosen_snapshot_indexed_by_id(tmp_path):
    first, last = cone(30, 0.02, seed=1), cone(40, 0.02, seed=2)
    shuffled = last.sample(frac=1.0, random_state=1)     # ranks write atoms in any order
    path = write(tmp_path, dump_text({100: first, 2500: shuffled}))
    assert dump_steps(path) == [100, 2500]
    snapshot = read_snapshot(path)
    assert snapshot.step == 2500
    assert list(snapshot.atoms.columns) == ["mol", "type", "x", "y", "z", "vx", "vy", "vz",
                                            "radius", "fx", "fy", "fz"]
    pd.testing.assert_frame_equal(snapshot.atoms[["x", "y", "z"]], last[["x", "y", "z"]],
                                  check_exact=False, rtol=1e-12)
    np.testing.assert_array_equal(snapshot.box, [[-0.1, 0.1], [-0.1, 0.1], [0.0, 0.2]])
    assert read_snapshot(path, step=100).atoms.shape[0] == len(first)
    with pytest.raises(DumpError, match="no snapshot at step 7; its steps are 100, 2500"):
        read_snapshot(path, step=7)


def test_empty_dump_is_a_clear_error(tmp_path):
    with pytest.raises(DumpError, match="is empty"):
        read_snapshot(write(tmp_path, ""))


def test_missing_dump_is_a_clear_error(tmp_path):
    with pytest.raises(DumpError, match="does not exist"):
        read_snapshot(tmp_path / "nothing")


@pytest.mark.parametrize("cut, message", [
    (lambda text: text[: text.rindex("\n", 0, len(text) - 2000) + 1],
     r"truncated: step 2500 announces \d+ atoms but holds only \d+"),
    (lambda text: text[:-7], "truncated: the last row of step 2500 is incomplete"),
    (lambda text: text[: text.rindex("ITEM: BOX")], "truncated"),
    (lambda text: text[: text.rindex("ITEM: ATOMS")] + "ITEM: ATOMS id x y z\n1 0.1",
     "truncated"),
])
def test_truncated_dump_is_a_clear_error(tmp_path, cut, message):
    text = dump_text({100: cone(30, 0.02, seed=1), 2500: cone(30, 0.02, seed=2)})
    with pytest.raises(DumpError, match=message):
        read_snapshot(write(tmp_path, cut(text)))


def test_missing_columns_are_a_clear_error(tmp_path):
    path = write(tmp_path, dump_text({5: cone(30, 0.02)}, columns=["id", "type", "x", "y"]))
    with pytest.raises(DumpError, match=r"lacks the column\(s\) z; it has id type x y"):
        read_snapshot(path)


@pytest.mark.parametrize("text, message", [
    ("hello world\n", "not a LIGGGHTS text dump: line 1"),
    ("ITEM: TIMESTEP\nten\n", "line 2 should hold a number"),
    ("ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS ff ff ff\n0 1\n0 1\n0 1\n"
     "ITEM: ATOMS id x y z\n1 0 0 0\n2 0 zero 0\n", "non-numeric values in column"),
    ("ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS ff ff ff\n0 1\n0 1\n0 1\n"
     "ITEM: ATOMS id x y z\n1 0 0 0\n2 0 0\n", "too few or bad values"),
])
def test_corrupt_dump_is_a_clear_error(tmp_path, text, message):
    with pytest.raises(DumpError, match=message):
        read_snapshot(write(tmp_path, text))


# --- the command -------------------------------------------------------------------------------

def test_repose_command_prints_json_and_writes_profile_and_picture(tmp_path, capsys):
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    path = write(run_dir, dump_text({0: cylinder_fill(0.02, 0.04), 9000: cone(33, 0.05, seed=8)}))
    assert main(["repose", str(path)]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["regime"] == "pile" and result["step"] == 9000
    assert result["angle_of_repose_deg"] == pytest.approx(33, abs=1.0)
    for key in ("angle_std_deg", "height_m", "base_radius_m", "n_beads"):
        assert isinstance(result[key], (int, float))
    assert sorted(p.name for p in run_dir.iterdir()) == ["dump.heap", "heap.png", "profile.csv",
                                                         "repose.json"]
    assert (run_dir / "heap.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    profile = pd.read_csv(run_dir / "profile.csv")
    assert {"sector", "r_m", "z_m", "flank"} <= set(profile.columns) and profile["flank"].any()
    assert json.loads((run_dir / "repose.json").read_text()) == result


def test_repose_command_knows_the_base_edge_and_the_lost_beads(tmp_path, capsys):
    heap = cut_at_edge(cone(30, 0.05, seed=10), 0.04)
    fallen = cylinder_fill(0.01, DIAMETER, seed=11).assign(z=-0.019)
    frame = pd.concat([heap, fallen], ignore_index=True)
    frame.index = pd.RangeIndex(1, len(frame) + 1, name="id")
    path = write(tmp_path, dump_text({100: frame}))
    assert main(["repose", str(path), "--base-z", "0", "--disk-radius", "0.04",
                 "--lost-below", "0"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["regime"] == "edge" and result["angle_of_repose_deg"] is None
    assert result["n_beads_lost"] == len(fallen) and result["n_beads"] == len(heap)
    assert result["disk_radius_m"] == 0.04 and result["fixed_base"] is False
    assert main(["repose", str(path), "--base-z", "0", "--disk-radius", "0.04",
                 "--lost-below", "0", "--fixed-base"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["regime"] == "pile" and result["angle_of_repose_deg"] == pytest.approx(30, abs=1.5)


def test_repose_command_reports_a_column_for_the_chosen_step(tmp_path, capsys):
    path = write(tmp_path, dump_text({0: cylinder_fill(0.02, 0.04), 9000: cone(33, 0.05)}))
    out = tmp_path / "analysis"
    assert main(["repose", str(path), "--step", "0", "--out", str(out)]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["regime"] == "column" and "standing column" in result["regime_reason"]
    assert result["angle_of_repose_deg"] is None and result["height_ratio"] is None
    assert (out / "heap.png").is_file() and (out / "profile.csv").is_file()


def test_repose_command_bad_dump_is_one_clear_line(tmp_path, capsys):
    path = write(tmp_path, "")
    assert main(["repose", str(path)]) == 2
    error = capsys.readouterr().err
    assert error == f"flexchain repose: error: {path} is empty\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dump.heap"]


def test_repose_command_takes_the_settled_height(tmp_path, capsys):
    shape = frustum(50, 0.05, 0.025, seed=8)
    path = write(tmp_path, dump_text({0: shape}))
    height = measure_heap(shape).height_m
    assert main(["repose", str(path), "--settled-height", str(height / 0.95)]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["regime"] == "column" and result["height_ratio"] == pytest.approx(0.95)
    assert result["settled_height_m"] == pytest.approx(height / 0.95)
    assert main(["repose", str(path), "--settled-height", "0"]) == 2
    assert "--settled-height must be a positive height in m, got 0.0" in capsys.readouterr().err


def test_criteria_are_parameters():
    frame = cone(30, 0.05, seed=2)
    strict = measure_heap(frame, criteria=HeapCriteria(max_angle_deg=20.0))
    assert strict.regime == COLUMN and "walls" in strict.reason
    assert measure_heap(frame, criteria=HeapCriteria(n_sectors=12)).angle_deg == pytest.approx(
        30, abs=1.0)
