"""The build produces build/liggghts, and stock granular LIGGGHTS works in it on 1 and 2 ranks."""
import math
import os

import numpy as np
import pytest
import vtk
from scipy import stats
from vtk.util.numpy_support import vtk_to_numpy

from conftest import DECKS
from flexchain_tools.measure.dump import read_snapshot
from flexchain_tools.running.liggghts import LIGGGHTS_BINARY

SETTLE_DECK = DECKS / "in.stock_settle"
N_SPHERES = 6 * 6 * 8
DIAMETER = 0.002
MASS = 7850 * math.pi * DIAMETER**3 / 6
FLOOR_AREA = 0.016 * 0.016


def test_build_produces_executable():
    assert LIGGGHTS_BINARY.is_file()
    assert os.access(LIGGGHTS_BINARY, os.X_OK)


@pytest.fixture(scope="module")
def settled(liggghts_binary, tmp_path_factory):
    """The last thermo line and the settled heights (m, sorted) of the stock settle deck, on 1
    and on 2 MPI ranks."""
    from flexchain_tools.running.liggghts import run_liggghts, thermo_tables

    final = {}
    for nprocs in (1, 2):
        workdir = tmp_path_factory.mktemp(f"settle_np{nprocs}")
        output = run_liggghts(SETTLE_DECK, workdir, nprocs=nprocs, binary=liggghts_binary,
                              timeout=600)
        assert f"on {nprocs} procs" in output
        heights = np.sort(read_snapshot(workdir / "settled.dump").atoms["z"].to_numpy())
        final[nprocs] = (thermo_tables(output)[-1].iloc[-1], heights)
    return final


@pytest.mark.parametrize("nprocs", [1, 2])
def test_settle_keeps_every_sphere(settled, nprocs):
    row, heights = settled[nprocs]
    assert row["Atoms"] == N_SPHERES and len(heights) == N_SPHERES


@pytest.mark.parametrize("nprocs", [1, 2])
def test_settled_packing_is_at_rest_and_plausibly_high(settled, nprocs):
    row, _ = settled[nprocs]
    # At rest: kinetic energy per sphere far below the energy of a fall by one diameter.
    assert row["KinEng"] / N_SPHERES < 1e-3 * MASS * 9.81 * DIAMETER
    # Height of a packing of volume fraction phi on the floor: H = N V / (A phi). Random packings
    # in a small box lie between 0.45 (loose, wall-dominated) and 0.68 (dense); the mean centre
    # height of a uniform column is H/2.
    volume = N_SPHERES * math.pi * DIAMETER**3 / 6
    height = {phi: volume / (FLOOR_AREA * phi) for phi in (0.45, 0.68)}
    assert height[0.68] / 2 < row["zmean"] < height[0.45] / 2 + DIAMETER / 2
    assert height[0.68] < row["zmax"] + DIAMETER / 2 < height[0.45] + DIAMETER


def test_one_and_two_ranks_settle_to_the_same_heights(settled):
    """Another rank count sums the forces in another order, and the settle amplifies the
    rounding, so the packings need not be equal. Measured on this deck with 1, 2, 3 and 4 ranks:
    the mean height differed by at most 34 um (1 and 2 ranks: not at all), the sorted heights by
    at most 0.87 mm at the top, and a two-sample Kolmogorov-Smirnov test between any two gave
    p >= 0.98. Allowed: 0.1 mm on the mean (3 times the largest seen) and p > 0.01."""
    (one, z1), (two, z2) = settled[1], settled[2]
    assert abs(z1.mean() - z2.mean()) < 1e-4
    assert one["zmean"] == pytest.approx(z1.mean(), abs=1e-8)       # the dump is the last state
    assert stats.ks_2samp(z1, z2).pvalue > 0.01
    assert abs(z1[-1] - z2[-1]) < DIAMETER / 2                     # the top (0.36 mm seen)


def test_vtk_dump_reads_back_with_vtk(run_deck):
    run = run_deck(SETTLE_DECK, nprocs=2, steps=200, vtk=1)
    path = run.workdir / "particles_200.vtk"
    assert path.is_file(), sorted(p.name for p in run.workdir.iterdir())
    reader = vtk.vtkGenericDataObjectReader()
    reader.SetFileName(str(path))
    reader.Update()
    data = reader.GetOutput()
    assert data.GetNumberOfPoints() == N_SPHERES
    point_data = data.GetPointData()
    radius = vtk_to_numpy(point_data.GetArray("radius"))
    np.testing.assert_allclose(radius, DIAMETER / 2)
    velocity = vtk_to_numpy(point_data.GetArray("v"))
    assert velocity.shape == (N_SPHERES, 3)
    points = vtk_to_numpy(data.GetPoints().GetData())
    assert points[:, 2].min() > 0.0
