"""Contact overlaps (measure/overlap.py): placed beads of known overlap, and the quick run
against a brute force over all bead pairs with the links taken from its data file."""
import json

import numpy as np
import pandas as pd
import pytest

from analysis_reference import data_topology
from conftest import flexchain
from flexchain_tools.measure.dump import read_snapshot
from flexchain_tools.measure.overlap import (contact_overlaps, overlap_outputs, plate_radius_of,
                                             run_overlaps)
from flexchain_tools.measure.run_folder import RunFolder

R = 1e-3


def _beads(rows):
    """atoms indexed by id from (id, x, y, z, radius) rows."""
    return pd.DataFrame(rows, columns=["id", "x", "y", "z", "radius"]).set_index("id")


def test_each_kind_of_contact_and_what_is_left_out():
    high = 0.01                          # far above the plate
    atoms = _beads([
        (1, 0.0, 0.0, high, R),                      # presses into 2 by 2e-6 m
        (2, 2 * R - 2e-6, 0.0, high, R),
        (3, 4 * R - 3e-6, 0.0, high, R),             # linked to 2, 1e-6 deep: not a contact
        (4, 0.0, 0.0, R - 3e-7, R),                  # on the plate, 3e-7 m deep
        (5, 0.02, 0.0, R - 5e-7, R),                 # 5e-7 m below the plate, 20 mm out
        (6, 0.0, 0.03, high, R),                     # 1e-9 m apart from 7: no contact
        (7, 2 * R + 1e-9, 0.03, high, R),
        (8, 0.05, 0.05, high, 1.5 * R),              # radii R and 1.5 R, 4e-6 m deep
        (9, 0.05 + 2.5 * R - 4e-6, 0.05, high, R),
    ])
    linked = np.array([[3, 2]])
    found = np.sort(contact_overlaps(atoms, linked, plate_radius=np.inf))
    expected = np.sort([2e-6 / R, 3e-7 / R, 5e-7 / R, 4e-6 / (1.25 * R)])
    np.testing.assert_allclose(found, expected, rtol=1e-6)
    # a plate of 10 mm leaves bead 5 off its edge; no plate, neither bead on it counts
    np.testing.assert_allclose(np.sort(contact_overlaps(atoms, linked, plate_radius=0.01)),
                               np.sort([2e-6 / R, 3e-7 / R, 4e-6 / (1.25 * R)]), rtol=1e-6)
    np.testing.assert_allclose(np.sort(contact_overlaps(atoms, linked, plate_radius=None)),
                               np.sort([2e-6 / R, 4e-6 / (1.25 * R)]), rtol=1e-6)
    # without the link, 2 and 3 touch
    assert len(contact_overlaps(atoms, np.empty((0, 2)), plate_radius=None)) == 3


def test_the_plate_of_each_protocol():
    assert plate_radius_of("lift", None, None) == np.inf
    assert plate_radius_of("funnel", None, None) == np.inf
    assert plate_radius_of("pour", "flat", 0.04) == 0.04
    assert plate_radius_of("pour", "rough", 0.04) is None


def _brute_force(atoms, bonds):
    """Every pair by a double loop over ids, and every bead below z = 0 + R."""
    linked = {frozenset(map(int, pair)) for pair in bonds}
    ids = atoms.index.to_numpy()
    xyz = atoms[["x", "y", "z"]].to_numpy()
    radius = atoms["radius"].to_numpy()
    found = []
    for a in range(len(ids)):
        d = np.sqrt(((xyz[a + 1:] - xyz[a]) ** 2).sum(axis=1))
        for k in np.nonzero(d < radius[a + 1:] + radius[a])[0]:
            b = a + 1 + k
            if frozenset((int(ids[a]), int(ids[b]))) not in linked:
                found.append((radius[a] + radius[b] - d[k]) / (0.5 * (radius[a] + radius[b])))
        if xyz[a, 2] < radius[a]:
            found.append((radius[a] - xyz[a, 2]) / radius[a])
    return np.array(found)


def test_the_quick_run_against_a_brute_force(quick_run):
    atoms = read_snapshot(quick_run / "final.dump", require=("id", "x", "y", "z",
                                                              "radius")).atoms
    bonds, _ = data_topology(quick_run / "chains.data")
    reference = _brute_force(atoms, bonds)
    found = run_overlaps(quick_run, np.inf)
    rest = found["at_rest"]
    assert rest.n_contacts == len(reference) > len(atoms)       # a packed heap: > 1 per bead
    assert rest.max_over_R == pytest.approx(reference.max(), rel=1e-9)
    assert rest.mean_over_R == pytest.approx(reference.mean(), rel=1e-9)
    # while the tube lifted: the lift's dumps, between its first and last step in the log
    lift = RunFolder.open(quick_run).phases().set_index("phase").loc["lift"]
    steps = [s for s in RunFolder.open(quick_run).steps()
             if lift.start_step <= s <= lift.end_step]
    assert found["forming"].n_snapshots == len(steps) > 1
    assert found["phase"] == "lift"


def test_the_heap_summary_and_the_command_agree(quick_run):
    outputs = json.loads((quick_run / "summary.json").read_text())["outputs"]
    again = overlap_outputs(quick_run, np.inf)
    for name, value in again.items():
        assert outputs[name] == value, name
    assert 0 < outputs["mean_overlap_at_rest"] < outputs["max_overlap_at_rest"]
    result = flexchain("overlap", quick_run)
    assert result.returncode == 0, result.stderr
    assert f"at rest largest {outputs['max_overlap_at_rest']:.1e}" in result.stdout
    assert "during the lift" in result.stdout


def test_a_folder_without_its_final_dump_is_refused(quick_run, tmp_path):
    copy = tmp_path / "run"
    copy.mkdir()
    (copy / "case.json").write_text((quick_run / "case.json").read_text())
    result = flexchain("overlap", copy)
    assert result.returncode != 0
    assert "final.dump does not exist" in result.stderr
