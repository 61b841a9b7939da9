"""The chain builder: valid, self-avoiding, deterministic chains in a data file LIGGGHTS reads."""
import math
import re

import numpy as np
import pytest
from scipy import stats
from scipy.spatial import cKDTree

from flexchain_tools.cli import main
from flexchain_tools.core.errors import UserError
from flexchain_tools.measure.dump import read_snapshot
from flexchain_tools.model.chain_builder import (Box, Cylinder, _cap_directions, build_chains,
                                                 chains_for_fill_height, write_data_file)

D = 2e-3
L0 = 1e-3
TOL = 1e-12   # m: rounding of coordinates


def parse_data_file(path):
    """The header counts and the Atoms, Bonds, Angles tables of a data file, read independently
    of the builder."""
    lines = path.read_text().splitlines()
    header, sections, current = {}, {}, None
    for line in lines[1:]:
        words = line.split()
        if not words:
            continue
        if words[0] in ("Atoms", "Bonds", "Angles", "Velocities", "Masses"):
            current = words[0]
            sections[current] = []
        elif current is None:
            if words[-1] in ("xhi", "yhi", "zhi"):       # "lo hi xlo xhi"
                header[" ".join(words[2:])] = (float(words[0]), float(words[1]))
            else:                                         # "count name"
                header[" ".join(words[1:])] = int(words[0])
        else:
            sections[current].append([float(w) for w in words])
    return header, {name: np.array(rows) for name, rows in sections.items()}


def check_chains(path, n_chains, m, container, gap_range=(0.0, L0), theta0=140.0):
    header, sections = parse_data_file(path)
    n = n_chains * m
    assert header["atoms"] == n
    assert header["bonds"] == n_chains * (m - 1)
    assert header["angles"] == n_chains * max(m - 2, 0)
    assert header["atom types"] == header["bond types"] == header["angle types"] == 1
    atoms = sections["Atoms"]
    assert atoms.shape == (n, 8)     # id type x y z diameter density molecule
    ids = atoms[:, 0].astype(int)
    np.testing.assert_array_equal(ids, np.arange(1, n + 1))
    np.testing.assert_array_equal(atoms[:, 1], 1)
    np.testing.assert_array_equal(atoms[:, 7].astype(int), (ids - 1) // m + 1)
    np.testing.assert_array_equal(atoms[:, 5], D)
    np.testing.assert_array_equal(atoms[:, 6], 7850)
    x = atoms[:, 2:5]

    # Inside the container, whole beads.
    if isinstance(container, Cylinder):
        assert (np.hypot(x[:, 0], x[:, 1]) + D / 2 <= container.radius + TOL).all()
    else:
        assert (np.abs(x[:, 0]) + D / 2 <= container.lx / 2 + TOL).all()
        assert (np.abs(x[:, 1]) + D / 2 <= container.ly / 2 + TOL).all()
    assert (x[:, 2] - D / 2 >= -TOL).all() and (x[:, 2] + D / 2 <= container.height + TOL).all()
    # The box of the data file holds every bead.
    for axis, name in enumerate("xyz"):
        lo, hi = header[f"{name}lo {name}hi"]
        assert lo <= x[:, axis].min() and x[:, axis].max() <= hi

    chains = x.reshape(n_chains, m, 3)
    if m >= 2:
        bonds = sections["Bonds"]
        np.testing.assert_array_equal(bonds[:, 2:], np.column_stack(
            [ids.reshape(n_chains, m)[:, :-1].ravel(), ids.reshape(n_chains, m)[:, 1:].ravel()]))
        gaps = np.linalg.norm(np.diff(chains, axis=1), axis=2) - D
        assert gaps.min() >= gap_range[0] - TOL and gaps.max() <= gap_range[1] + TOL
    else:
        assert "Bonds" not in sections and "Angles" not in sections
    if m >= 3:
        angles = sections["Angles"]
        np.testing.assert_array_equal(angles[:, 3], bonds[:, 2].reshape(n_chains, m - 1)[:, 1:]
                                      .ravel())       # the vertex is the middle bead
        back = chains[:, :-2] - chains[:, 1:-1]
        ahead = chains[:, 2:] - chains[:, 1:-1]
        cos = np.sum(back * ahead, axis=2) / (np.linalg.norm(back, axis=2)
                                             * np.linalg.norm(ahead, axis=2))
        bend = np.degrees(np.arccos(np.clip(cos, -1, 1)))
        assert bend.min() >= theta0 - 1e-6

    # No two beads overlap: every pair closer than a diameter is a linked pair touching at gap 0.
    pairs = cKDTree(x).query_pairs(D - TOL, output_type="ndarray")
    assert pairs.size == 0, f"{len(pairs)} overlapping pairs, e.g. {pairs[:3]}"
    return header, sections


@pytest.mark.parametrize("m", [1, 2, 4, 12, 24])
def test_chains_in_a_cylinder_satisfy_every_constraint(tmp_path, m):
    container = Cylinder(0.02, 0.12)
    n_chains = 600 // m
    chain_set = build_chains(n_chains, m, container, seed=5)
    write_data_file(chain_set, tmp_path / "chains.data")
    check_chains(tmp_path / "chains.data", n_chains, m, container)


@pytest.mark.parametrize("gap", [0.0, L0])
def test_chains_in_a_box_at_the_ends_of_the_gap_range(tmp_path, gap):
    container = Box(0.03, 0.02, 0.08)
    chain_set = build_chains(40, 12, container, gap=gap, theta0_deg=150.0, seed=2)
    write_data_file(chain_set, tmp_path / "chains.data")
    check_chains(tmp_path / "chains.data", 40, 12, container, gap_range=(gap, gap), theta0=150.0)


def test_a_dense_large_fill_has_no_overlap_across_chains(tmp_path):
    container = Cylinder(0.03, 0.2)
    chain_set = build_chains(400, 12, container, packing=0.2, seed=9)
    write_data_file(chain_set, tmp_path / "chains.data")
    check_chains(tmp_path / "chains.data", 400, 12, container)
    # the chains are packed: many beads of different chains within two diameters of each other
    x = chain_set.positions.reshape(-1, 3)
    mol = np.repeat(np.arange(400), 12)
    pairs = cKDTree(x).query_pairs(2 * D, output_type="ndarray")
    assert (mol[pairs[:, 0]] != mol[pairs[:, 1]]).sum() > 1000


def test_a_tall_fill_grows_in_slabs_that_stack_without_overlap(tmp_path):
    # 100 chains of 12 in a tube 8 mm wide: at the asked packing of 0.3 the fill would be 0.33 m,
    # 41 tube widths, so it grows in ceil(41 / SLAB_ASPECT) = 3 slabs of 33 or 34 chains.
    container = Cylinder(0.004, 1.0)
    chain_set = build_chains(100, 12, container, packing=0.3, seed=3)
    write_data_file(chain_set, tmp_path / "chains.data")
    check_chains(tmp_path / "chains.data", 100, 12, container)
    z = chain_set.positions[..., 2]
    slabs = [z[:33], z[33:67], z[67:]]
    for below, above in zip(slabs, slabs[1:]):
        assert below.max() + D <= above.min() + TOL     # the slab above starts on its top
    assert chain_set.fill_height == pytest.approx(z.max() + D / 2)
    assert 0.1 < chain_set.packing < 0.2


def test_slabs_of_a_given_number_of_chains_stack_in_chain_order(tmp_path):
    # The fed funnel's portions: 50 chains of 12 in slabs of 20, 20 and 10 chains, each above the
    # one before, numbered from the bottom slab up, although the fill is short enough for one.
    container = Cylinder(0.0175, 0.5)
    chain_set = build_chains(50, 12, container, packing=0.3, seed=4, slab_chains=20)
    write_data_file(chain_set, tmp_path / "chains.data")
    check_chains(tmp_path / "chains.data", 50, 12, container)
    z = chain_set.positions[..., 2]
    slabs = [z[:20], z[20:40], z[40:]]
    for below, above in zip(slabs, slabs[1:]):
        assert below.max() + D <= above.min() + TOL
    one_fill = build_chains(50, 12, container, packing=0.3, seed=4).positions[..., 2]
    assert one_fill[:20].max() > one_fill[20:].min()        # unsorted: the chains interleave
    for bad in (0, 2.5):
        with pytest.raises(UserError, match="chains per slab must be an integer of at least 1"):
            build_chains(50, 12, container, slab_chains=bad)


def test_same_seed_same_file_other_seed_other_file(tmp_path):
    container = Cylinder(0.02, 0.1)
    for name, seed in (("a", 3), ("b", 3), ("c", 4)):
        write_data_file(build_chains(30, 12, container, seed=seed), tmp_path / f"{name}.data")
    assert (tmp_path / "a.data").read_bytes() == (tmp_path / "b.data").read_bytes()
    assert (tmp_path / "a.data").read_bytes() != (tmp_path / "c.data").read_bytes()


# The sampler's turn angle t between consecutive links (chain_builder's docstring): cos(t)
# uniform on [cos(t_max), 1], t_max = 180 deg - theta0, i.e. the density sin(t)/(1 - cos(t_max)).
T_MAX = math.radians(180.0 - 140.0)
MEAN_TURN = (math.sin(T_MAX) - T_MAX * math.cos(T_MAX)) / (1 - math.cos(T_MAX))   # 26.45 deg


def turn_cdf(t):
    return (1 - np.cos(np.clip(t, 0.0, T_MAX))) / (1 - math.cos(T_MAX))


def turn_angles(positions):
    """The turn between consecutive links of each chain (rad), all chains."""
    bonds = np.diff(positions, axis=1)
    cos = np.sum(bonds[:, 1:] * bonds[:, :-1], axis=2) / (
        np.linalg.norm(bonds[:, 1:], axis=2) * np.linalg.norm(bonds[:, :-1], axis=2))
    return np.arccos(np.clip(cos, -1, 1)).ravel()


def assert_stated_density(turns):
    """The mean within 4 standard errors of MEAN_TURN and a Kolmogorov-Smirnov test against the
    stated density at the 1% level. The samples are seeded, so the outcome is fixed; a correct
    sampler fails either with a chance below 1e-2."""
    standard_error = turns.std() / math.sqrt(len(turns))
    assert abs(turns.mean() - MEAN_TURN) < 4 * standard_error, \
        (math.degrees(turns.mean()), math.degrees(MEAN_TURN))
    assert stats.kstest(turns, turn_cdf).pvalue > 0.01


def test_the_sampler_draws_turns_with_the_stated_density():
    rng = np.random.default_rng(7)
    axis = rng.normal(size=(4000, 3))
    axis /= np.linalg.norm(axis, axis=1)[:, None]
    directions = _cap_directions(rng, axis, np.full(len(axis), math.cos(T_MAX)), 10)
    assert np.allclose(np.linalg.norm(directions, axis=2), 1.0)
    turns = np.arccos(np.clip(np.einsum("nkj,nj->nk", directions, axis), -1, 1)).ravel()
    assert len(turns) == 40000 and turns.max() <= T_MAX
    assert_stated_density(turns)
    # the test can tell: turns uniform in angle (mean 20 deg) are rejected by both checks
    uniform = rng.random(len(turns)) * T_MAX
    assert stats.kstest(uniform, turn_cdf).pvalue < 1e-6
    assert abs(uniform.mean() - MEAN_TURN) > 20 * uniform.std() / math.sqrt(len(uniform))


def test_dilute_chains_follow_the_stated_density():
    """100 chains of 12 at a packing of 0.01: almost no candidate is rejected, so the built
    chains keep the sampler's density (1000 turns)."""
    chain_set = build_chains(100, 12, Cylinder(0.05, 0.3), packing=0.01, seed=1)
    turns = turn_angles(chain_set.positions)
    assert turns.max() <= T_MAX + 1e-9
    assert_stated_density(turns)


def test_chains_are_random_walks_not_straight_rods():
    chain_set = build_chains(200, 12, Cylinder(0.03, 0.2), seed=1)
    turns = np.degrees(turn_angles(chain_set.positions))
    # at the default packing of 0.15 rejections shift the mean turn by about 2 deg (28.2 deg
    # here, chain_builder's docstring), never beyond t_max
    assert turns.max() <= 40 + 1e-6
    assert abs(turns.mean() - math.degrees(MEAN_TURN)) < 3.0
    bonds = np.diff(chain_set.positions, axis=1)
    directions = bonds[:, 0] / np.linalg.norm(bonds[:, 0], axis=1)[:, None]
    assert np.abs(directions.mean(axis=0)).max() < 0.15      # no preferred direction


def test_fill_height_sets_the_number_of_chains():
    container = Cylinder(0.02, 0.1)
    n = chains_for_fill_height(0.05, 12, container, D, packing=0.15)
    assert n == int(0.15 * math.pi * 0.02**2 * 0.05 / (math.pi * D**3 / 6) / 12)
    chain_set = build_chains(n, 12, container, packing=0.15, seed=1)
    assert chain_set.fill_height <= container.height
    assert chain_set.fill_height == pytest.approx(
        chain_set.positions[..., 2].max() + D / 2)


@pytest.mark.parametrize("kwargs, message", [
    (dict(chain_length=0), "chain length M must be an integer of at least 1"),
    (dict(chain_length=-3), "chain length M must be an integer of at least 1"),
    (dict(n_chains=0), "number of chains must be an integer of at least 1"),
    (dict(diameter=-2e-3), "bead diameter must be positive"),
    (dict(density=0.0), "density must be positive"),
    (dict(gap=1.5e-3), r"initial gap must lie in \[0, l0\]"),
    (dict(gap=-1e-4), r"initial gap must lie in \[0, l0\]"),
    (dict(l0=-1e-3), "l0"),
    (dict(theta0_deg=200.0), r"theta0 .* must lie in \[0, 180\]"),
    (dict(packing=0.5), r"packing fraction must lie in \(0, 0.3\]"),
    (dict(container=Cylinder(-0.01, 0.1)), "positive radius and height"),
    (dict(container=Box(0.02, 0.0, 0.1)), "positive sides"),
    (dict(container=Cylinder(0.0005, 0.1)), "does not fit"),
    (dict(n_chains=5000), "do not fit in the cylinder"),
])
def test_bad_requests_get_a_clear_error(kwargs, message):
    arguments = dict(n_chains=10, chain_length=12, container=Cylinder(0.02, 0.1))
    arguments.update(kwargs)
    with pytest.raises(UserError, match=message):
        build_chains(**arguments)


def test_a_request_that_cannot_be_grown_fails_in_bounded_time():
    # The first estimate fits (0.3 of the volume) but random growth cannot reach it: the builder
    # rises to the container's top, gives up after its bounded number of rounds and says so.
    container = Cylinder(0.01, 0.02)
    n = chains_for_fill_height(0.02, 4, container, D, packing=0.3)
    with pytest.raises(UserError, match="could not place .* use fewer beads or a larger"):
        build_chains(n, 4, container, packing=0.3, seed=1, max_rounds=300)


def test_command_line_writes_the_file_and_refuses_to_overwrite(tmp_path, capsys):
    out = tmp_path / "c.data"
    args = ["build-chains", "-M", "4", "--beads", "203", "--cylinder", "0.015", "0.08",
            "-o", str(out), "--seed", "7"]
    assert main(args) == 0
    assert '"chains": 50' in capsys.readouterr().out
    check_chains(out, 50, 4, Cylinder(0.015, 0.08))
    assert main(args) == 2
    assert "exists; use --force" in capsys.readouterr().err
    assert main(args + ["--force"]) == 0


@pytest.mark.parametrize("args, message", [
    (["-M", "0", "--chains", "5"], "chain length M must be at least 1"),
    (["-M", "12", "--chains", "100000"], "do not fit"),
    (["-M", "12", "--fill-height", "0.5"], "exceeds the container height"),
    (["-M", "12", "--beads", "5"], "fewer than one chain"),
])
def test_command_line_bad_input_is_one_clear_line(tmp_path, capsys, args, message):
    code = main(["build-chains", *args, "--cylinder", "0.02", "0.1", "-o", str(tmp_path / "x")])
    error = capsys.readouterr().err
    assert code == 2
    assert error.startswith("flexchain build-chains: error:") and message in error
    assert error.count("\n") == 1
    assert not (tmp_path / "x").exists()


READ_DECK = """\
atom_style     hybrid granular molecular
atom_modify    map array
boundary       f f f
newton         off
communicate    single vel yes
units          si
bond_style     harmonic
read_data      chains.data
bond_coeff     1 1.0e3 0.0025
neighbor       0.0005 bin
neigh_modify   delay 0
fix  m1 all property/global kn peratomtypepair 1 1.0e6
fix  m2 all property/global kt peratomtypepair 1 1.0e6
fix  m3 all property/global gamman peratomtypepair 1 1.0e5
fix  m4 all property/global gammat peratomtypepair 1 1.0e5
fix  m5 all property/global coefficientFriction peratomtypepair 1 0.5
pair_style     gran model hooke/stiffness tangential history
pair_coeff     * *
timestep       1.0e-6
fix            integr all nve/sphere
compute        mass all property/atom mass
compute        mtot all reduce sum c_mass
thermo_style   custom step atoms c_mtot
dump           d all custom 1 dump.check id mol type x y z radius mass
run            0
"""


@pytest.mark.parametrize("m, nprocs", [(12, 2), (1, 1)])
def test_liggghts_reads_the_data_file(run_deck, tmp_path, m, nprocs):
    n_chains = 240 // m
    chain_set = build_chains(n_chains, m, Cylinder(0.015, 0.08), seed=11)
    workdir = tmp_path / "run"
    workdir.mkdir()
    write_data_file(chain_set, workdir / "chains.data")
    run = run_deck(READ_DECK, nprocs=nprocs)
    out = run.output
    assert re.search(rf"^\s+{n_chains * m} atoms$", out, re.MULTILINE)
    if m > 1:
        assert re.search(rf"^\s+{n_chains * (m - 1)} bonds$", out, re.MULTILINE)
        assert re.search(rf"^\s+{n_chains * (m - 2)} angles$", out, re.MULTILINE)
        assert re.search(r"^\s+2 = max # of 1-2 neighbors$", out, re.MULTILINE)
    else:
        assert not re.search(r"^\s+\d+ bonds$", out, re.MULTILINE)
    bead_mass = 7850 * math.pi * D**3 / 6
    assert run.thermo[-1]["mtot"].iloc[-1] == pytest.approx(n_chains * m * bead_mass, rel=1e-6)
    # LIGGGHTS put every value in its column: molecule, position, radius, mass per bead.
    atoms = read_snapshot(workdir / "dump.check", require=("mol", "x", "y", "z", "radius")).atoms
    assert len(atoms) == n_chains * m
    np.testing.assert_array_equal(atoms["mol"], (atoms.index - 1) // m + 1)
    np.testing.assert_allclose(atoms[["x", "y", "z"]], chain_set.positions.reshape(-1, 3),
                               rtol=0, atol=1e-7)   # the dump prints 6 digits
    np.testing.assert_allclose(atoms["radius"], D / 2)
    np.testing.assert_allclose(atoms["mass"], bead_mass, rtol=1e-5)
