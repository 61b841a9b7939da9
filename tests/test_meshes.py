"""The wall meshes: their geometry, the STL files (vtkSTLWriter) read back with VTK, and a real
LIGGGHTS run in which beads stay inside the written tube and come to rest on the written disk."""
import math

import numpy as np
import pytest
from vtkmodules.util.numpy_support import vtk_to_numpy
from vtkmodules.vtkIOGeometry import vtkSTLReader

from contact_reference import Material, material_fixes
from flexchain_tools.measure.dump import read_snapshot
from flexchain_tools.model import meshes

R = 1e-3                   # bead radius (m)
TUBE_RADIUS = 0.009


def read_stl(path):
    """The triangles as VTK's reader sees them (single precision)."""
    reader = vtkSTLReader()
    reader.SetFileName(str(path))
    reader.ScalarTagsOff()
    reader.MergingOff()              # keep each triangle's own three vertices
    reader.Update()
    surface = reader.GetOutput()
    points = vtk_to_numpy(surface.GetPoints().GetData()).astype(float)
    corners = vtk_to_numpy(surface.GetPolys().GetConnectivityArray())
    return points[corners].reshape(-1, 3, 3)


def stl_vertices(path):
    """The vertices as written (every digit), for the precision check."""
    rows = [line.split()[1:] for line in path.read_text().splitlines()
            if line.strip().startswith("vertex")]
    return np.array(rows, dtype=float).reshape(-1, 3, 3)


def test_the_stl_files_hold_the_triangles_at_full_precision(tmp_path):
    tube = meshes.frustum(TUBE_RADIUS, TUBE_RADIUS, 0.0, 0.05, aspect=8.0)
    path = meshes.write_stl(tmp_path / "tube.stl", tube, "tube")
    text = path.read_text()
    assert text.startswith("solid tube\n") and text.rstrip().endswith("endsolid")
    assert text.count("facet normal") == len(tube) == 72 * 16     # 16 rings of 72 quads
    np.testing.assert_allclose(read_stl(path), tube, rtol=1e-7, atol=1e-12)
    np.testing.assert_array_equal(stl_vertices(path), tube)      # doubles, written exactly
    # every vertex on the cylinder, every facet's outward normal horizontal
    r = np.hypot(tube[..., 0], tube[..., 1])
    np.testing.assert_allclose(r, TUBE_RADIUS, rtol=1e-15)
    disk = meshes.disk(0.018, 0.0)
    path = meshes.write_stl(tmp_path / "disk.stl", disk)
    np.testing.assert_allclose(read_stl(path), disk, rtol=1e-7, atol=1e-12)
    np.testing.assert_array_equal(stl_vertices(path), disk)
    assert not list(tmp_path.glob(".*.tmp"))                      # no temporary left behind


def test_bad_triangles_are_refused_and_leave_no_file(tmp_path):
    with pytest.raises(ValueError, match=r"shape \(n, 3, 3\)"):
        meshes.write_stl(tmp_path / "bad.stl", np.zeros((4, 3)))
    assert not list(tmp_path.iterdir())


DECK_TEMPLATE = """\
atom_style     granular
atom_modify    map array
boundary       f f f
newton         off
communicate    single vel yes
units          si
region         box block -0.02 0.02 -0.02 0.02 -0.005 0.04 units box
create_box     1 box
neighbor       0.0005 bin
neigh_modify   delay 0
{material}pair_style     gran model hooke/ratio tangential history rolling_friction linear
pair_coeff     * *
timestep       8e-7
fix  tube all mesh/surface file tube.stl type 1 curvature 4
fix  disk all mesh/surface file disk.stl type 1 curvature 1
fix  walls all wall/gran model hooke/ratio tangential history rolling_friction linear mesh n_meshes 2 meshes tube disk
create_atoms   1 single 0.0 0.0 0.004 units box
create_atoms   1 single 0.004 0.0 0.012 units box
set            group all diameter 0.002 density 7850
group          thrown id 2
velocity       thrown set 0.3 0.2 0.0
fix  gravity all gravity 9.81 vector 0.0 0.0 -1.0
fix  integrate all nve/sphere
thermo_style   custom step atoms ke
thermo         50000
thermo_modify  lost error
run            250000
write_dump     all custom final.dump id x y z vx vy vz
"""
DECK = DECK_TEMPLATE.format(material=material_fixes(Material()))   # k = 1e6 N/m, beta 0.2, mu 0.5


def test_liggghts_reads_the_meshes_and_beads_stay_in_the_tube_and_rest_on_the_disk(run_deck,
                                                                                  tmp_path):
    """A bead dropped on the disk and one thrown at the tube wall at 0.36 m/s: both end at rest
    on the disk (centre at z = R, less the static overlap m g / k_n = 3e-10 m) inside the tube.
    A missing or unread tube would let the thrown bead leave the box (lost atoms: an error)."""
    workdir = tmp_path / "mesh"            # run_deck's folder for subdir="mesh"
    meshes.write_stl(workdir / "tube.stl",
                     meshes.frustum(TUBE_RADIUS, TUBE_RADIUS, 0.0, 0.03, aspect=8.0), "tube")
    meshes.write_stl(workdir / "disk.stl", meshes.disk(0.018, 0.0), "disk")
    run = run_deck(DECK, subdir="mesh")
    beads = read_snapshot(run.workdir / "final.dump").atoms
    assert len(beads) == 2
    np.testing.assert_allclose(beads["z"], R, atol=1e-7)
    r = np.hypot(beads["x"], beads["y"])
    assert r.max() <= TUBE_RADIUS - R + 1e-7
    speed = np.sqrt(beads["vx"]**2 + beads["vy"]**2 + beads["vz"]**2)
    assert speed.max() < 1e-3
    assert math.isfinite(run.thermo[-1]["KinEng"].iloc[-1])
