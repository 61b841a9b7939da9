"""Triangle meshes (ASCII STL) of the heap geometries: an open tube, a funnel and a disk.

All are surfaces of revolution about the z axis, built from `segments` facets around; the
walls of the decks read them with `fix mesh/surface`, which takes ASCII STL.
"""
import math

import numpy as np
from vtkmodules.util.numpy_support import numpy_to_vtk, numpy_to_vtkIdTypeArray
from vtkmodules.vtkCommonCore import vtkPoints
from vtkmodules.vtkCommonDataModel import vtkCellArray, vtkPolyData
from vtkmodules.vtkIOGeometry import vtkSTLWriter

from flexchain_tools.core.atomic import atomic_path


def _ring(radius, z, segments):
    angle = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    return np.column_stack([radius * np.cos(angle), radius * np.sin(angle), np.full(segments, z)])


def frustum(r_bottom, r_top, z_bottom, z_top, segments=72, aspect=3.0):
    """The open side surface between two coaxial rings: a tube if the radii are equal.

    It is cut into rings of quads no taller than `aspect` times their width, so that no
    triangle has an angle below atan(1/aspect) (18 deg): LIGGGHTS refuses elements whose
    smallest angle is below the mesh's curvature setting. The decks use a curvature of 4 deg,
    below the 360/72 = 5 deg between neighbouring facets: LIGGGHTS merges facets that meet at a
    smaller angle, and gives a bead that touches two merged facets the contact of the one it
    came to first, an order that differs with the number of MPI ranks
    (tests/test_pour_ranks.py)."""
    if min(r_bottom, r_top) < 0 or max(r_bottom, r_top) == 0 or z_top <= z_bottom:
        raise ValueError("a frustum needs radii >= 0 (not both 0) and z_top > z_bottom")
    width = 2 * math.pi * (min(r_bottom, r_top) or max(r_bottom, r_top)) / segments  # a cone: the base
    slant = math.hypot(r_top - r_bottom, z_top - z_bottom)
    n_rings = max(1, math.ceil(slant / (aspect * width)))
    levels = np.linspace(0.0, 1.0, n_rings + 1)
    rings = [_ring(r_bottom + f * (r_top - r_bottom), z_bottom + f * (z_top - z_bottom), segments)
             for f in levels]
    triangles = []
    for lower, upper in zip(rings[:-1], rings[1:]):
        for k in range(segments):
            n = (k + 1) % segments
            triangles.append([lower[k], lower[n], upper[n]])
            triangles.append([lower[k], upper[n], upper[k]])
    return np.array(triangles)


def disk(radius, z, segments=72):
    """A flat disk at height z, as a fan of triangles around its centre (normal +z)."""
    if radius <= 0:
        raise ValueError("a disk needs a radius > 0")
    rim = _ring(radius, z, segments)
    centre = np.array([0.0, 0.0, z])
    return np.array([[centre, rim[k], rim[(k + 1) % segments]] for k in range(segments)])


def write_stl(path, triangles, name="flexchain"):
    """Write triangles (n, 3, 3) as an ASCII STL solid `name` with VTK's writer (vertices at
    full double precision); the file appears complete or not at all."""
    triangles = np.asarray(triangles, dtype=float)
    if triangles.ndim != 3 or triangles.shape[1:] != (3, 3) or len(triangles) == 0:
        raise ValueError(f"triangles must have the shape (n, 3, 3), n >= 1, got {triangles.shape}")
    points = vtkPoints()
    points.SetDataTypeToDouble()
    points.SetData(numpy_to_vtk(triangles.reshape(-1, 3), deep=True))
    corners = np.arange(3 * len(triangles), dtype=np.int64)
    cells = vtkCellArray()
    cells.SetData(numpy_to_vtkIdTypeArray(np.append(corners[::3], len(corners)), deep=True),
                  numpy_to_vtkIdTypeArray(corners, deep=True))
    surface = vtkPolyData()
    surface.SetPoints(points)
    surface.SetPolys(cells)
    with atomic_path(path) as temporary:
        writer = vtkSTLWriter()
        writer.SetFileName(str(temporary))
        writer.SetInputData(surface)
        writer.SetFileTypeToASCII()
        writer.SetHeader(name)
        if writer.Write() != 1 or writer.GetErrorCode():
            raise OSError(f"vtkSTLWriter could not write {path} (error code "
                          f"{writer.GetErrorCode()})")
    return path
