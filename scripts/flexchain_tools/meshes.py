"""Triangle meshes (ASCII STL) of the heap geometries: an open tube, a funnel and a disk.

All are surfaces of revolution about the z axis, built from `segments` facets around; the
walls of the decks read them with `fix mesh/surface`.
"""
import math

import numpy as np

from flexchain_tools.atomic import write_text_atomic


def _ring(radius, z, segments):
    angle = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    return np.column_stack([radius * np.cos(angle), radius * np.sin(angle), np.full(segments, z)])


def frustum(r_bottom, r_top, z_bottom, z_top, segments=72, aspect=3.0):
    """The open side surface between two coaxial rings: a tube if the radii are equal.

    It is cut into rings of quads no taller than `aspect` times their width, so that no
    triangle has an angle below atan(1/aspect) (18 deg): LIGGGHTS refuses elements whose
    smallest angle is below the mesh's curvature setting (the decks use 6 deg, above the
    360/72 = 5 deg between neighbouring facets)."""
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
    """Write triangles (n, 3, 3) as ASCII STL; the file appears complete or not at all."""
    normals = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    lines = [f"solid {name}"]
    for normal, triangle in zip(normals, triangles):
        lines.append("  facet normal {:.9e} {:.9e} {:.9e}".format(*normal))
        lines.append("    outer loop")
        lines.extend("      vertex {:.9e} {:.9e} {:.9e}".format(*vertex) for vertex in triangle)
        lines.append("    endloop")
        lines.append("  endfacet")
    lines.append(f"endsolid {name}")
    write_text_atomic(path, "\n".join(lines) + "\n")
    return path
