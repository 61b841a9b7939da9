"""chain/link and chain/flex together, in the model's settings file: free flight of a bent,
stretched chain conserves linear and angular momentum, and a chain crossing the boundary of two
MPI subdomains moves the same on 1 and 2 ranks (with the communication cutoff chain/link sets)."""
import math

import numpy as np
import pytest

from flexchain_tools.measure.dump import read_snapshot
from flexchain_tools.running.liggghts import REPO_ROOT

D0 = 2e-3
DENSITY = 7850.0
N_BEADS = 10


def zigzag_chain():
    """Beads on a 3D zigzag: every bend is 110 deg (below theta0 = 140: the flex stop acts) and
    every gap 1.3 mm (above l0 = 1 mm: the locked branch acts). The chain crosses x = 0."""
    rng = np.random.default_rng(7)
    bond = D0 + 1.3e-3
    positions = [np.array([-4.5 * bond * math.sin(math.radians(55)), 0.0, 0.01])]
    direction = np.array([1.0, 0.0, 0.0])
    turn = math.radians(70.0)            # 180 - 110
    for k in range(1, N_BEADS):
        if k > 1:
            # turn by 70 deg about an axis perpendicular to the direction, alternating sides
            axis = np.cross(direction, rng.normal(size=3))
            axis /= np.linalg.norm(axis)
            direction = (direction * math.cos(turn) + np.cross(axis, direction) * math.sin(turn))
        positions.append(positions[-1] + bond * direction)
    positions = np.array(positions)
    positions[:, 0] -= positions[:, 0].mean()   # straddle x = 0
    velocities = rng.normal(scale=0.05, size=(N_BEADS, 3))
    omegas = rng.normal(scale=5.0, size=(N_BEADS, 3))
    return positions, velocities, omegas


STRETCH = 0.24     # gap - l0 in bead diameters: just below chain/link's stretch warning (0.25)


def stretched_chain(n=8):
    """A straight chain along x with every gap at l0 + 0.24 d and bead 3 0.05 mm left of x = 0:
    bead 5, two links to its right at x = 6.91 mm, must be a ghost of rank 0 with newton_bond
    off, and bead 4 at 3.43 mm with newton_bond on. chain/link's ghost cutoff covers 7.0 and
    3.5 mm (two and one links at the warning limit)."""
    bond = D0 + 1e-3 + STRETCH * D0
    positions = np.zeros((n, 3))
    positions[:, 0] = (np.arange(n) - 2) * bond - 0.05e-3
    positions[:, 2] = 0.01
    rng = np.random.default_rng(3)
    velocities = rng.normal(scale=0.01, size=(n, 3))
    return positions, velocities, np.zeros((n, 3))


def data_file(positions, velocities, omegas):
    n = len(positions)
    lines = ["flexchain test chain", "", f"{n} atoms", f"{n - 1} bonds", f"{n - 2} angles", "",
             "1 atom types", "1 bond types", "1 angle types", "",
             "-0.05 0.05 xlo xhi", "-0.05 0.05 ylo yhi", "-0.05 0.05 zlo zhi", "", "Atoms", ""]
    lines += [f"{i + 1} 1 {x:.17g} {y:.17g} {z:.17g} {D0} {DENSITY} 1"
              for i, (x, y, z) in enumerate(positions)]
    lines += ["", "Velocities", ""]
    lines += [f"{i + 1} {v[0]:.17g} {v[1]:.17g} {v[2]:.17g} {w[0]:.17g} {w[1]:.17g} {w[2]:.17g}"
              for i, (v, w) in enumerate(zip(velocities, omegas))]
    lines += ["", "Bonds", ""] + [f"{i} 1 {i} {i + 1}" for i in range(1, n)]
    lines += ["", "Angles", ""] + [f"{i} 1 {i - 1} {i} {i + 1}" for i in range(2, n)]
    return "\n".join(lines) + "\n"


DECK = f"""
atom_style     hybrid granular molecular
atom_modify    map array
boundary       f f f
newton         off ${{newton_bond}}
communicate    single vel yes
units          si
processors     * 1 1
read_data      chain.data
variable       gravity index 0.0
variable       inputs index {REPO_ROOT / 'inputs'}
include        {REPO_ROOT / 'inputs' / 'model.settings'}
timestep       2.0e-7
neigh_modify   every 1 delay 0 check ${{check}}
dump           d all custom ${{steps}} chain.*.dump id x y z vx vy vz omegax omegay omegaz mass radius fx fy fz
dump_modify    d sort id format "%d %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g"
thermo         ${{steps}}
run            ${{steps}}
"""


def run_chain(run_deck, tmp_path, nprocs, subdir, steps, newton_bond="off", chain=zigzag_chain,
              check="yes"):
    """check no: reneighbour (new ghosts, new bond and angle lists) on every step"""
    workdir = tmp_path / subdir        # the folder run_deck runs in
    workdir.mkdir()
    (workdir / "chain.data").write_text(data_file(*chain()))
    (workdir / "in.chain").write_text(DECK)
    run = run_deck(workdir / "in.chain", nprocs=nprocs, subdir=subdir, steps=steps,
                   newton_bond=newton_bond, check=check)
    start = read_snapshot(run.workdir / "chain.0.dump").atoms
    end = read_snapshot(run.workdir / f"chain.{steps}.dump").atoms
    return run, start, end


def momenta(frame):
    m = frame["mass"].to_numpy()[:, None]
    x = frame[["x", "y", "z"]].to_numpy()
    v = frame[["vx", "vy", "vz"]].to_numpy()
    omega = frame[["omegax", "omegay", "omegaz"]].to_numpy()
    inertia = 0.4 * frame["mass"].to_numpy() * frame["radius"].to_numpy() ** 2
    p = (m * v).sum(axis=0)
    ell = (np.cross(x, m * v) + inertia[:, None] * omega).sum(axis=0)
    return p, ell


def test_free_flight_conserves_momentum_and_angular_momentum(run_deck, tmp_path):
    run, start, end = run_chain(run_deck, tmp_path, 1, "flight", steps=4000)
    # the test must exercise both stops: the forces at step 0 are not zero, and they are
    # not those of chain/link alone (the bent angles add forces perpendicular to the links)
    forces = start[["fx", "fy", "fz"]].to_numpy()
    assert np.abs(forces).max() > 1.0
    p0, l0 = momenta(start)
    p1, l1 = momenta(end)
    scale_p = (start["mass"] * np.linalg.norm(start[["vx", "vy", "vz"]], axis=1)).sum()
    np.testing.assert_allclose(p1, p0, rtol=0, atol=1e-12 * scale_p)
    lever = np.linalg.norm(start[["x", "y", "z"]], axis=1).max()
    np.testing.assert_allclose(l1, l0, rtol=0, atol=1e-11 * scale_p * lever)
    # and the run moved the beads: positions changed by more than round-off
    moved = np.abs(end[["x", "y", "z"]].to_numpy() - start[["x", "y", "z"]].to_numpy()).max()
    assert moved > 1e-6


@pytest.mark.parametrize("newton_bond", ["off", "on"])
def test_chain_across_two_subdomains_moves_as_on_one_rank(run_deck, tmp_path, newton_bond):
    # newton_bond on: each angle is computed by the owner of its centre bead, so the ghost
    # cutoff covers one link instead of two
    steps = 3000
    one, _, end1 = run_chain(run_deck, tmp_path, 1, "np1", steps, newton_bond)
    two, start2, end2 = run_chain(run_deck, tmp_path, 2, "np2", steps, newton_bond)
    assert "on 2 procs" in two.output
    assert (start2["x"] < 0).any() and (start2["x"] > 0).any()   # it crosses the split at x = 0
    assert "communication cutoff raised" in two.output
    np.testing.assert_allclose(end2[["x", "y", "z"]], end1[["x", "y", "z"]], rtol=0, atol=1e-12)
    np.testing.assert_allclose(end2[["vx", "vy", "vz"]], end1[["vx", "vy", "vz"]],
                               rtol=0, atol=1e-8)


@pytest.mark.parametrize("newton_bond", ["off", "on"])
def test_chain_stretched_to_the_warning_limit_across_two_subdomains(run_deck, tmp_path,
                                                                      newton_bond):
    # the ghost cutoff covers the links up to the warning limit: reneighbour on every step while
    # the stretched links recoil, and compare with one rank
    steps = 400
    one, _, end1 = run_chain(run_deck, tmp_path, 1, "np1", steps, newton_bond, stretched_chain,
                             "no")
    two, start2, end2 = run_chain(run_deck, tmp_path, 2, "np2", steps, newton_bond,
                                  stretched_chain, "no")
    x = start2.sort_values("id")["x"].to_numpy()
    assert x[2] < 0 < x[3] and x[4] > 6.9e-3
    assert "Bond style chain/link: link" not in two.output          # no stretch warning
    assert f"Neighbor list builds = {steps}" in two.output
    np.testing.assert_allclose(end2[["x", "y", "z"]], end1[["x", "y", "z"]], rtol=0, atol=1e-12)
    np.testing.assert_allclose(end2[["vx", "vy", "vz"]], end1[["vx", "vy", "vz"]],
                               rtol=0, atol=1e-8)
