"""The lift's tube: the primitive wall zcylinder/edge (patches/0007-primitive-zcylinder-edge.patch).

A z cylinder present only above its lower edge z_e, which rises at the wall's speed `shear z v`;
a bead below the edge touches the rim, the circle (R, z_e). It replaced the triangle mesh of the
tube moved with fix move/mesh, so the main test runs both where their geometry coincides: in the
radial plane through a facet's centre the facet is tangent to the cylinder of radius
R_f = R cos(pi/72), and its lower edge to the circle (R_f, z_e), so a bead whose centre lies in
that plane has the same contact distance and normal with the mesh and with zcylinder/edge of
radius R_f. Beads are held in place (no time integration, as in test_contact_models.py) with
velocities and spins, so that damping, the tangential spring and rolling count; the tube moves.
"""
import math

import numpy as np
import pytest

from contact_reference import (HEADER, Bead, Material, bead_lines, material_fixes, normal_force,
                               read_dump, series)
from flexchain_tools.model import meshes
from flexchain_tools.running.liggghts import LiggghtsError

MODEL = "model hooke/ratio tangential history rolling_friction linear"
SEGMENTS = 72
R_MESH = 0.008                     # the mesh's vertices: the lift's 16 mm tube
TUBE_TOP = 0.006                   # the test mesh: one ring of facets, from z = 0
DT = 1e-6
SPEED = 0.05                       # m/s, the tube's
NSTEPS = 200                       # the rim rises by 10 um
MAT = Material()                   # k_n = k_t = 1e6 N/m, beta = 0.2, mu = mu_r = 0.5
D = 0.002
RAD = D / 2

DUMP = """\
dump d all custom 1 dump.forces id fx fy fz tqx tqy tqz
dump_modify d sort id format "%d %.17g %.17g %.17g %.17g %.17g %.17g"
"""


def tube_triangles():
    return meshes.frustum(R_MESH, R_MESH, 0.0, TUBE_TOP, segments=SEGMENTS, aspect=10.0)


def facet_plane(triangles, k):
    """(unit vector to the centre of facet k's lower edge, R_f): from the mesh's own vertices."""
    lower = triangles[2 * k][:2]                   # (lower[k], lower[k+1], upper[k+1])
    a, b = lower[0][:2], lower[1][:2]
    assert lower[0][2] == lower[1][2] == 0.0
    middle = 0.5 * (a + b)
    r_f = float(np.hypot(*middle))
    return middle / r_f, r_f


def wall_beads(triangles, overlap=1e-5):
    """Four beads, each in the radial plane through a facet's centre: inside touching the side,
    inside touching the rim, outside touching the side, outside touching the rim."""
    beads = []
    r_f = None
    # (facet, radial offset of the centre from R_f in bead radii, height, the rim's share)
    for k, side, spin in ((0, -1, (3.0, -5.0, 2.0)), (17, -1, (-4.0, 2.0, 6.0)),
                          (36, +1, (1.0, 7.0, -3.0)), (53, +1, (-2.0, -3.0, 5.0))):
        u, r_f = facet_plane(triangles, k)
        reach = RAD - overlap
        if k in (0, 36):                               # the side, above its diagonal
            rho, z = r_f + side * reach, 0.75 * TUBE_TOP
        else:                                          # the rim: 50 deg below the edge
            angle = math.radians(50.0)
            rho, z = r_f + side * reach * math.cos(angle), -reach * math.sin(angle)
        t = np.array([-u[1], u[0]])                    # along the facet
        v = 0.02 * t + (-0.01 if side < 0 else 0.01) * u
        beads.append(Bead(x=(rho * u[0], rho * u[1], z), v=(v[0], v[1], -0.004), omega=spin))
    return beads, r_f


def deck(beads, wall, extra=""):
    text = HEADER + material_fixes(MAT) + f"pair_style gran {MODEL}\npair_coeff * *\n"
    text += bead_lines(beads) + f"timestep {DT!r}\n" + wall + extra + DUMP + f"run {NSTEPS}\n"
    return text


MESH_WALL = f"""\
fix tube all mesh/surface file tube.stl type 1 curvature 4
fix tube_wall all wall/gran {MODEL} mesh n_meshes 1 meshes tube
fix lift all move/mesh mesh tube linear 0.0 0.0 {SPEED!r}
"""


def edge_wall(radius, z0=0.0, speed=SPEED, name="tube_wall", more=""):
    return (f"fix {name} all wall/gran {MODEL} primitive type 1 zcylinder/edge {radius!r} 0.0 0.0 "
            f"{z0!r} shear z {speed!r}{more}\n")


@pytest.fixture
def mesh_folder(tmp_path):
    """The folder of the mesh run, with the tube's STL in it (written at full precision)."""
    folder = tmp_path / "mesh"
    folder.mkdir()
    meshes.write_stl(folder / "tube.stl", tube_triangles(), "tube")
    return folder


def test_the_configurations_touch_only_their_facet(mesh_folder):
    """The geometry the comparison relies on: each bead reaches its own facet's plane or lower
    edge, and every vertex of the mesh (where neighbouring facets meet) is out of its reach."""
    triangles = tube_triangles()
    beads, r_f = wall_beads(triangles)
    assert r_f == pytest.approx(R_MESH * math.cos(math.pi / SEGMENTS), rel=1e-15)
    vertices = np.unique(triangles.reshape(-1, 3), axis=0)
    for bead in beads:
        nearest = np.min(np.linalg.norm(vertices - np.array(bead.x), axis=1))
        assert nearest > RAD + 2e-5, bead


def test_primitive_tube_gives_the_mesh_tubes_forces(run_deck, mesh_folder):
    """Per bead and step, forces and torques to 1e-12 of their largest value. Step 0 (the run's
    setup) apart: fix move/mesh gives the mesh's nodes their velocity at the first step only
    (FixMoveMesh::setup zeroes it), so there the mesh tube is a tube at rest, and it is the
    primitive with 'shear z 0' that matches it."""
    triangles = tube_triangles()
    beads, r_f = wall_beads(triangles)

    def frames(wall, subdir):
        return read_dump(run_deck(deck(beads, wall), subdir=subdir).workdir / "dump.forces")

    mesh = frames(MESH_WALL, "mesh")
    moving = frames(edge_wall(r_f), "primitive")
    at_rest = frames(edge_wall(r_f, speed=0.0), "primitive_at_rest")
    assert sorted(mesh) == sorted(moving) == list(range(NSTEPS + 1))
    for atom_id in range(1, len(beads) + 1):
        f_mesh, t_mesh = series(mesh, atom_id)
        f_prim, t_prim = series(moving, atom_id)
        f_rest, t_rest = series(at_rest, atom_id)
        scale_f, scale_t = np.abs(f_mesh).max(), np.abs(t_mesh).max()
        # every bead touches at every step
        assert (np.linalg.norm(f_mesh, axis=1) > 1.0).all(), atom_id
        np.testing.assert_allclose(f_prim[1:], f_mesh[1:], rtol=0, atol=1e-12 * scale_f)
        np.testing.assert_allclose(t_prim[1:], t_mesh[1:], rtol=0, atol=1e-12 * scale_t)
        np.testing.assert_allclose(f_rest[0], f_mesh[0], rtol=0, atol=1e-12 * scale_f)
        np.testing.assert_allclose(t_rest[0], t_mesh[0], rtol=0, atol=1e-12 * scale_t)
        # the tube's speed counts: at rest the forces differ by the tangential dashpot's share
        assert np.abs(f_rest[1:] - f_mesh[1:]).max() > 1e-3 * scale_f
    # the rim beads' overlap shrinks as the edge rises: their forces change along the run
    for atom_id in (2, 4):
        f_mesh, _ = series(mesh, atom_id)
        assert np.linalg.norm(f_mesh[-1]) < 0.8 * np.linalg.norm(f_mesh[0])


def test_side_above_the_edge_is_zcylinder_to_the_bit(run_deck):
    """Above its edge zcylinder/edge is zcylinder: the lift's switch from one to the other
    changes no force (the mesh tube's facets gave the wall beads a kick of up to 7.6 um)."""
    def at(rho, phi, z, **motion):
        return Bead(x=(rho * math.cos(phi), rho * math.sin(phi), z), **motion)

    beads = [at(0.007 + 1e-6, 0.3, 0.002, v=(0.01, -0.02, 0.0), omega=(2.0, 1.0, -4.0)),
             at(0.007 + 3e-6, 2.5, 0.0005 + RAD, v=(0.0, 0.01, 0.02), omega=(0.0, 5.0, 0.0)),
             at(0.009 - 2e-6, 4.4, 0.004, v=(0.01, 0.0, 0.01))]        # outside: two-sided
    plain = f"fix tube_wall all wall/gran {MODEL} primitive type 1 zcylinder 0.008 0.0 0.0 shear z {SPEED!r}\n"
    frames_plain = read_dump(run_deck(deck(beads, plain), subdir="plain").workdir / "dump.forces")
    frames_edge = read_dump(run_deck(deck(beads, edge_wall(0.008, z0=0.0005)),
                                     subdir="edge").workdir / "dump.forces")
    for atom_id in (1, 2, 3):
        f_plain, t_plain = series(frames_plain, atom_id)
        f_edge, t_edge = series(frames_edge, atom_id)
        assert (np.linalg.norm(f_plain, axis=1) > 0.5).all()
        np.testing.assert_array_equal(f_edge, f_plain)
        np.testing.assert_array_equal(t_edge, t_plain)


def test_the_edge_is_at_z0_when_created_and_rises_at_v(run_deck):
    """A still bead right below the rim (rho = R): the rim pushes it straight down with the
    overlap r - (z_e - z), z_e = z0 + v (t - t0), t0 the time the fix was created (here after
    37 steps without it), until the rising edge has left it; the separating speed v damps it."""
    z0, start = 0.001, 37
    z = z0 - RAD + 8e-6
    bead = Bead(x=(0.008, 0.0, z))
    text = HEADER + material_fixes(MAT) + f"pair_style gran {MODEL}\npair_coeff * *\n"
    text += bead_lines([bead]) + f"timestep {DT!r}\nrun {start}\n"
    text += edge_wall(0.008, z0=z0) + DUMP + f"run {NSTEPS}\n"
    frames = read_dump(run_deck(text).workdir / "dump.forces")
    force, torque = series(frames, 1)
    steps = np.arange(NSTEPS + 1)
    edge = z0 + steps * (SPEED * DT)
    expected = np.array([-normal_force(MAT, bead.mass, RAD - (e - z), SPEED) if RAD > e - z
                         else 0.0 for e in edge])
    np.testing.assert_allclose(force[:, 2], expected, rtol=1e-9, atol=1e-12)
    assert (force[:, :2] == 0).all() and (torque == 0).all()
    # in contact at first, none once the edge is more than a radius above the centre
    assert force[0, 2] < -5.0 and (force[-30:, 2] == 0).all()


def test_a_bead_below_the_rim_by_more_than_its_radius_feels_nothing(run_deck):
    """Below the edge only the rim acts: beads whose centres are more than a radius below it
    feel nothing, on the tube's circle, inside it and outside it; the control beads, on the
    other side of the tube at a distance of r - 5 um from the rim, do."""
    z0 = 0.002
    far, near = [], []
    for k, rho in enumerate((0.008, 0.0075, 0.0085)):
        phi = 2 * math.pi * k / 6                      # 6 places around the tube, 8 mm apart
        c, s = math.cos(phi), math.sin(phi)
        far.append(Bead(x=(rho * c, rho * s, z0 - RAD - 1e-7), v=(0.01, 0.01, 0.0)))
        depth = math.sqrt((RAD - 5e-6) ** 2 - (rho - 0.008) ** 2)
        near.append(Bead(x=(-rho * c, -rho * s, z0 - depth), v=(0.01, 0.01, 0.0)))
    frames = read_dump(run_deck(deck(far + near, edge_wall(0.008, z0=z0, speed=0.0)))
                       .workdir / "dump.forces")
    for atom_id in (1, 2, 3):
        force, torque = series(frames, atom_id)
        assert (force == 0).all() and (torque == 0).all()
    for atom_id in (4, 5, 6):
        force, _ = series(frames, atom_id)
        assert (np.linalg.norm(force, axis=1) > 1.0).all()


def test_history_from_carries_the_contact_history(run_deck):
    """A bead sliding on zcylinder, replaced after 60 steps by zcylinder/edge (edge below the
    bead) with history_from: the same forces to the bit as zcylinder throughout; without
    history_from the tangential spring starts again from zero."""
    bead = Bead(x=(0.007 + 2e-6, 0.0, 0.004), v=(0.0, 0.004, 0.001), omega=(0.0, 0.0, 3.0))
    head = HEADER + material_fixes(MAT) + f"pair_style gran {MODEL}\npair_coeff * *\n"
    head += bead_lines([bead]) + f"timestep {DT!r}\n" + DUMP
    plain = f"fix w1 all wall/gran {MODEL} primitive type 1 zcylinder 0.008 0.0 0.0 shear z {SPEED!r}\n"
    both = head + plain + "run 60\nrun 60\n"

    def replaced(more):
        return (head + plain + "run 60\n" + edge_wall(0.008, z0=0.001, name="w2", more=more)
                + "unfix w1\nrun 60\n")

    f_plain = series(read_dump(run_deck(both, subdir="plain").workdir / "dump.forces"), 1)
    f_kept = series(read_dump(run_deck(replaced(" history_from w1"), subdir="kept").workdir
                              / "dump.forces"), 1)
    f_lost = series(read_dump(run_deck(replaced(""), subdir="lost").workdir / "dump.forces"), 1)
    assert (np.linalg.norm(f_plain[0], axis=1) > 1.0).all()
    np.testing.assert_array_equal(f_kept[0], f_plain[0])
    np.testing.assert_array_equal(f_kept[1], f_plain[1])
    # without it the tangential spring (at the Coulomb limit after 60 steps) and the rolling
    # moment (below its cap) start again from zero
    assert np.abs(f_lost[0][61, 1:] - f_plain[0][61, 1:]).max() > 0.5
    assert np.abs(f_lost[1][-1] - f_plain[1][-1]).max() > 0.1 * np.abs(f_plain[1][-1]).max()


def test_a_tube_created_again_from_a_restart_with_edge_step_continues_to_the_bit(run_deck):
    """A resume during the lift: the run writes a restart after 37 steps and goes on; a second
    run reads it and creates the tube again under the same ID (its contact history comes from
    the restart) with edge_step 0. Its forces on a bead at the rim, sliding and rolling, are the
    first run's to the bit; without edge_step the edge starts again from z0."""
    z0, start = 0.001, 37
    bead = Bead(x=(0.008, 0.0, z0 - RAD + 8e-6), v=(0.0, 0.004, 0.0), omega=(0.0, 3.0, 0.0))
    settings = material_fixes(MAT) + f"pair_style gran {MODEL}\npair_coeff * *\n"
    first = (HEADER + settings + bead_lines([bead]) + f"timestep {DT!r}\n"
             + edge_wall(0.008, z0=z0, name="tube") + DUMP
             + f"run {start}\nwrite_restart edge.restart\nrun {NSTEPS}\n")
    frames = read_dump(run_deck(first, subdir="resume").workdir / "dump.forces")

    def resumed(more, name):
        text = ("read_restart edge.restart\nnewton off\ncommunicate single vel yes\n"
                "neighbor 0.0005 bin\nneigh_modify delay 0\n" + settings + f"timestep {DT!r}\n"
                + edge_wall(0.008, z0=z0, name="tube", more=more)
                + DUMP.replace("dump.forces", f"{name}.forces") + f"run {NSTEPS}\n")
        return read_dump(run_deck(text, subdir="resume").workdir / f"{name}.forces")

    again = resumed(" edge_step 0", "again")
    anew = resumed("", "anew")
    assert sorted(again) == list(range(start, start + NSTEPS + 1))
    force, torque = series(frames, 1)
    force_again, torque_again = series(again, 1)
    np.testing.assert_array_equal(force_again, force[start:])
    np.testing.assert_array_equal(torque_again, torque[start:])
    # in contact, with a tangential force and a rolling moment, for most of the resumed run
    assert (np.linalg.norm(force[start:start + 100], axis=1) > 1.0).all()
    assert np.abs(force[start:start + 100, 1]).min() > 0 and np.abs(torque[start]).max() > 0
    # without edge_step the edge is back at z0: the bead overlaps the rim more than it did
    force_anew, _ = series(anew, 1)
    assert abs(force_anew[1, 2]) > abs(force[start + 1, 2]) * 1.05


@pytest.mark.parametrize("wall,message", [
    (edge_wall(0.008, more="").replace("shear z", "shear x"), "use 'shear z v'"),
    (edge_wall(0.008, speed=-0.01), "the edge only rises"),
    (edge_wall(0.008, more=" history_from nowhere"), "'history_from' needs the ID"),
    (edge_wall(0.008) + "reset_timestep 0\n", "Cannot reset timestep with a time-dependent fix"),
    (edge_wall(0.008, more=" edge_step -1"), "'edge_step' needs a step from 0 to the current one"),
    (edge_wall(0.008, more=" edge_step 5"), "'edge_step' needs a step from 0 to the current one"),
    (f"fix w all wall/gran {MODEL} primitive type 1 zcylinder 0.008 0.0 0.0 edge_step 0\n",
     "'edge_step' is for zcylinder/edge only"),
], ids=["shear_x", "descending", "history_from_unknown", "reset_timestep", "edge_step_negative",
        "edge_step_ahead", "edge_step_not_edge"])
def test_refused_uses(run_deck, wall, message):
    beads = [Bead(x=(0.0, 0.0, 0.003))]
    with pytest.raises(LiggghtsError, match=message.replace("(", r"\(").replace(")", r"\)")):
        run_deck(deck(beads, wall))
