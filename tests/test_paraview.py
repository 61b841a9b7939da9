"""The ParaView files that `heap` writes at the end of a run (and `vtp` on demand), read back
with vtk and checked against the dumps."""
import xml.etree.ElementTree as ElementTree

import numpy as np
import pytest
import vtk
from vtk.util.numpy_support import vtk_to_numpy

from conftest import flexchain
from flexchain_tools.measure.dump import read_links, read_snapshot
from flexchain_tools.measure.run_folder import RunFolder
from flexchain_tools.model.presets import PRESETS

DT, L0 = PRESETS["quick"].dt, 1e-3   # the quick preset's time step; model.settings' l0


def read_vtp(path):
    reader = vtk.vtkXMLPolyDataReader()
    reader.SetFileName(str(path))
    reader.Update()
    return reader.GetOutput()


@pytest.mark.parametrize("which", [0, -1])
def test_a_vtp_holds_the_beads_and_the_links_of_its_step(quick_run, which):
    step = RunFolder.open(quick_run).steps()[which]
    data = read_vtp(quick_run / "vtp" / f"chains_{step}.vtp")
    atoms = read_snapshot(quick_run / f"dump/heap.{step}.dump").atoms
    links = read_links(quick_run / f"links/links.{step}.dump").links
    assert data.GetNumberOfPoints() == len(atoms) == 720
    assert data.GetNumberOfLines() == len(links) == 660
    points = data.GetPointData()
    ids = vtk_to_numpy(points.GetArray("id"))
    np.testing.assert_array_equal(ids, atoms.index)
    np.testing.assert_allclose(vtk_to_numpy(data.GetPoints().GetData()),
                               atoms[["x", "y", "z"]].to_numpy())
    np.testing.assert_allclose(vtk_to_numpy(points.GetArray("velocity")),
                               atoms[["vx", "vy", "vz"]].to_numpy())
    np.testing.assert_array_equal(vtk_to_numpy(points.GetArray("mol")), atoms["mol"])
    np.testing.assert_array_equal(vtk_to_numpy(points.GetArray("radius")), atoms["radius"])
    np.testing.assert_array_equal(vtk_to_numpy(points.GetArray("type")), atoms["type"])
    # each line joins the beads of its link, and carries that link's tension, gap and state
    connectivity = vtk_to_numpy(data.GetLines().GetConnectivityArray()).reshape(-1, 2)
    np.testing.assert_array_equal(ids[connectivity], links[["batom1", "batom2"]].to_numpy())
    cells = data.GetCellData()
    tension = vtk_to_numpy(cells.GetArray("tension"))
    np.testing.assert_array_equal(tension, -links["force"].to_numpy())
    gap = links["dist"].to_numpy() - 2 * 1e-3
    np.testing.assert_allclose(vtk_to_numpy(cells.GetArray("gap")), gap, atol=1e-15)
    np.testing.assert_array_equal(vtk_to_numpy(cells.GetArray("taut")), gap >= L0)


def test_the_pvd_lists_every_step_at_its_time(quick_run):
    steps = RunFolder.open(quick_run).steps()
    collection = ElementTree.parse(quick_run / "chains.pvd").getroot()
    assert collection.get("type") == "Collection"
    entries = collection.findall("Collection/DataSet")
    assert [e.get("file") for e in entries] == [f"vtp/chains_{step}.vtp" for step in steps]
    np.testing.assert_allclose([float(e.get("timestep")) for e in entries],
                               np.array(steps) * DT)
    assert len(entries) > 10 and all((quick_run / e.get("file")).is_file() for e in entries)


def test_the_vtp_command_writes_elsewhere(quick_run, tmp_path):
    result = flexchain("vtp", quick_run, "--out", tmp_path)
    assert result.returncode == 0, result.stderr
    written = sorted(p.name for p in (tmp_path / "vtp").iterdir())
    assert written == sorted(p.name for p in (quick_run / "vtp").iterdir())
    assert (tmp_path / "chains.pvd").read_text() == (quick_run / "chains.pvd").read_text()
    assert not list(tmp_path.rglob("*.tmp"))     # no temporary file left behind
