"""A mesh wall acts on the group of its fix wall/gran only
(patches/0009-mesh-wall-acts-on-its-group.patch).

Stock LIGGGHTS 3.8 put every particle into a mesh's neighbour list whatever the wall's group, and
resolved their contacts: the pour's rough base (fixed beads sitting on the disk mesh, outside
the wall's group `poured`) got contacts and forces at every step. Here four beads rest on a
disk mesh at z = 0 with velocities and spins (no time integration, so the contacts' histories
grow by one increment a step; tests/contact_reference.py): beads 1 and 2 in the wall's group,
beads 3 and 4 not.
"""
import numpy as np
import pytest

from contact_reference import (DUMP, HEADER, Bead, Material, bead_lines, contact_series,
                               material_fixes, read_dump, series)
from flexchain_tools.model import meshes

MODEL = "model hooke/ratio tangential history rolling_friction linear"
MAT = Material()                   # k_n = k_t = 1e6 N/m, beta = 0.2, mu = mu_r = 0.5
DT = 1e-7
NSTEPS = 40
OVERLAP = 2e-6
R = Bead(x=(0.0, 0.0, 0.0)).radius  # the reference bead's (diameter 2 mm)
DISK_RADIUS = 0.009


def _on_triangle(k, v, omega, rho=0.006):
    """A bead above the middle of the disk's triangle k (of 72, 5 degrees each), pressed into it."""
    angle = np.radians(5.0 * k + 2.5)
    return Bead(x=(rho * np.cos(angle), rho * np.sin(angle), R - OVERLAP), v=v, omega=omega)


BEADS = [_on_triangle(4, (0.01, -0.02, -0.003), (3.0, -5.0, 2.0)),
         _on_triangle(25, (-0.02, 0.0, 0.002), (-4.0, 2.0, 6.0)),
         _on_triangle(43, (0.0, 0.01, -0.001), (1.0, 7.0, -3.0)),
         _on_triangle(61, (0.02, 0.01, 0.0), (-2.0, -3.0, 5.0))]
IN_WALL_GROUP = (1, 2)
OUTSIDE = (3, 4)


def deck(mesh_group, wall_group):
    text = HEADER + material_fixes(MAT) + f"pair_style gran {MODEL}\npair_coeff * *\n"
    text += bead_lines(BEADS)
    text += "group held id 1 2\n"
    text += f"fix plate {mesh_group} mesh/surface file disk.stl type 1 curvature 1\n"
    text += f"fix plate_wall {wall_group} wall/gran {MODEL} mesh n_meshes 1 meshes plate\n"
    return text + f"timestep {DT!r}\n" + DUMP.format(every=1) + f"run {NSTEPS}\n"


@pytest.fixture
def forces(run_deck, tmp_path):
    """forces(mesh_group, wall_group) -> {atom id: (force[n, 3], torque[n, 3])}"""
    def run(mesh_group, wall_group):
        folder = tmp_path / f"{mesh_group}-{wall_group}"
        folder.mkdir()
        meshes.write_stl(folder / "disk.stl", meshes.disk(DISK_RADIUS, 0.0), "disk")
        frames = read_dump(run_deck(deck(mesh_group, wall_group),
                                    subdir=folder.name).workdir / "dump.forces")
        assert sorted(frames) == list(range(NSTEPS + 1))
        return {atom_id: series(frames, atom_id) for atom_id in range(1, len(BEADS) + 1)}
    return run


def test_each_bead_touches_the_disk_inside_one_triangle():
    """The reference's plane contact holds only if the contact circle, of radius
    sqrt(2 R overlap), lies inside one triangle: twice that from its edges and its corners."""
    contact_radius = np.sqrt(2 * R * OVERLAP)
    triangles = meshes.disk(DISK_RADIUS, 0.0)
    assert len(triangles) == 72
    corners = triangles.reshape(-1, 3)[:, :2]
    for bead in BEADS:
        xy = np.array(bead.x[:2])
        angle = np.degrees(np.arctan2(xy[1], xy[0])) % 360.0
        to_side = min(angle % 5.0, 5.0 - angle % 5.0)
        assert np.linalg.norm(xy) * np.sin(np.radians(to_side)) > 2 * contact_radius
        assert np.linalg.norm(corners - xy, axis=1).min() > 2 * contact_radius


def test_a_wall_on_all_acts_on_every_bead_as_the_plane_contact(forces):
    """The reference: the seed's contact against the plane z = 0, eqs. 9-14."""
    on_all = forces("all", "all")
    for atom_id, bead in enumerate(BEADS, start=1):
        force, torque = on_all[atom_id]
        expected_force, expected_torque, _ = contact_series(MAT, bead, nsteps=NSTEPS, dt=DT)
        scale_f, scale_t = np.abs(expected_force).max(), np.abs(expected_torque).max()
        np.testing.assert_allclose(force, expected_force, rtol=0, atol=1e-9 * scale_f)
        np.testing.assert_allclose(torque, expected_torque, rtol=0, atol=1e-9 * scale_t)
        assert force[:, 2].min() > 1.0                           # in contact at every step


def test_a_wall_on_a_group_leaves_the_other_beads_alone(forces):
    """The wall's group gets the forces of the wall on all, to the bit; the others none (stock
    LIGGGHTS gave them the same contacts as the group's)."""
    on_all = forces("all", "all")
    on_group = forces("all", "held")
    for atom_id in IN_WALL_GROUP:
        np.testing.assert_array_equal(on_group[atom_id][0], on_all[atom_id][0])
        np.testing.assert_array_equal(on_group[atom_id][1], on_all[atom_id][1])
    for atom_id in OUTSIDE:
        assert (on_group[atom_id][0] == 0).all() and (on_group[atom_id][1] == 0).all()
        assert np.abs(on_all[atom_id][0]).max() > 1.0


def test_the_meshs_group_also_chooses_who_sees_it(forces):
    """fix mesh/surface's group: the particles that see the mesh (its manual), as before."""
    seen = forces("held", "all")
    on_all = forces("all", "all")
    for atom_id in IN_WALL_GROUP:
        np.testing.assert_array_equal(seen[atom_id][0], on_all[atom_id][0])
    for atom_id in OUTSIDE:
        assert (seen[atom_id][0] == 0).all() and (seen[atom_id][1] == 0).all()
