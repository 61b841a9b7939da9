"""bond_style chain/link (eq. 15), the exclusion of linked beads from granular contacts
(patches/0003-neigh-gran-special-bonds.patch), the ghost cutoff and the time-step checks.

Reference values come from tests/chain_reference.py (numpy, from the seed's equations)."""
import re

import numpy as np
import pytest

from chain_reference import (D0, L0, LinkCoeffs, bead_mass, deck, dump_forces, dump_links, join,
                             link_energy, link_force, make_beads, reference_forces, run_failing,
                             write_data)

# k_c differs from the contact k_n, so that a linked overlap that also felt a contact would show
COEFFS = LinkCoeffs(k_nt1=50.0, k_nt2=5.0e5, l0=L0, k_c=2.0e6)
K_N = 1.0e6


def pair_at(g, y, z, x_centre=0.0, d=D0):
    """Two linked beads along x with gap g (up to round-off), centred on x_centre."""
    half = 0.5 * (d + g)
    return make_beads([[x_centre - half, y, z], [x_centre + half, y, z]], d=d, bonds=[(1, 2)])


def gap(beads, i, j):
    """The gap as the C++ code computes it (r from dx*dx+dy*dy+dz*dz, radius = d/2)."""
    dx, dy, dz = beads.x[i - 1] - beads.x[j - 1]
    return np.sqrt(dx * dx + dy * dy + dz * dz) - (0.5 * beads.d[i - 1] + 0.5 * beads.d[j - 1])


def grid_of_pairs(gaps, spacing=6.0e-3):
    side = int(np.ceil(np.sqrt(len(gaps))))
    return join(*[pair_at(g, spacing * (k % side - side / 2), spacing * (k // side - side / 2))
                  for k, g in enumerate(gaps)])


@pytest.fixture
def run_beads(run_deck, tmp_path):
    """run_beads(beads, coeffs, nprocs=1, subdir="run", box=..., **deck options) -> DeckRun"""

    def run(beads, coeffs=COEFFS, nprocs=1, subdir="run", box=0.03, **options):
        workdir = tmp_path / subdir
        workdir.mkdir(parents=True, exist_ok=True)
        write_data(workdir / "data.beads", beads, box=box)
        return run_deck(deck(coeffs, **options), nprocs=nprocs, subdir=subdir)

    return run


@pytest.fixture
def fail_beads(tmp_path, liggghts_binary):
    """fail_beads(beads, coeffs, nprocs=1, **deck options) -> the ERROR line(s)"""

    def run(beads, coeffs=COEFFS, nprocs=1, box=0.03, **options):
        workdir = tmp_path / "fail"
        workdir.mkdir(parents=True, exist_ok=True)
        write_data(workdir / "data.beads", beads, box=box)
        return run_failing(workdir, deck(coeffs, **options), nprocs, liggghts_binary)

    return run


def assert_forces(run, beads, coeffs=COEFFS, k_n=None, rtol=1e-10):
    got = dump_forces(run.workdir)[["fx", "fy", "fz"]].to_numpy()
    want = reference_forces(beads, coeffs, k_n=k_n)
    scale = np.max(np.abs(want))
    np.testing.assert_allclose(got, want, rtol=rtol, atol=rtol * scale)
    return got


# --- eq. 15 on every branch and at both switch points -------------------------------------

BRANCH_GAPS = [-2.0e-5, -1.0e-9, 0.0, 1.0e-9, 0.3e-3, L0 - 1.0e-9, L0, L0 + 1.0e-9, L0 + 2.0e-4]
FD_CENTRES = [-1.5e-5, 0.4e-3, L0 + 1.0e-4]
FD_STEP = 1.0e-8


def test_link_force_and_energy_on_every_branch(run_beads):
    gaps = BRANCH_GAPS + [g + s for g in FD_CENTRES for s in (-FD_STEP, FD_STEP)]
    beads = grid_of_pairs(gaps)
    run = run_beads(beads)

    # the pairs meant to sit exactly on the switch points do
    g_actual = np.array([gap(beads, i, j) for i, j in beads.bonds])
    assert g_actual[BRANCH_GAPS.index(0.0)] == 0.0
    assert g_actual[BRANCH_GAPS.index(L0)] == L0

    forces = assert_forces(run, beads)
    links = dump_links(run.workdir)
    keys = [(min(i, j), max(i, j)) for i, j in beads.bonds]
    eng = links.loc[keys, "eng"].to_numpy()
    force = links.loc[keys, "force"].to_numpy()
    np.testing.assert_allclose(eng, link_energy(g_actual, COEFFS), rtol=1e-12, atol=1e-30)
    np.testing.assert_allclose(force, link_force(g_actual, COEFFS), rtol=1e-12, atol=1e-20)
    # compute bond/local's force is the force on each bead along the line of centres
    first = np.array([i for i, _ in beads.bonds]) - 1
    np.testing.assert_allclose(-forces[first, 0], force, rtol=1e-12, atol=1e-20)
    # compute pe/atom bond gives each bead half of each of its links' energy
    per_atom = dump_forces(run.workdir)["c_epa"].to_numpy()
    np.testing.assert_allclose(per_atom[first], 0.5 * eng, rtol=1e-12, atol=1e-30)
    np.testing.assert_allclose(per_atom[first + 1], 0.5 * eng, rtol=1e-12, atol=1e-30)
    # compute pe bond sums the same energies (thermo prints 8 digits)
    assert run.thermo[-1]["ebond"].iloc[0] == pytest.approx(eng.sum(), rel=1e-6)

    # continuity: just either side of g = 0 and g = l0 the force differs by at most k*dg
    f = dict(zip(BRANCH_GAPS, force))
    assert abs(f[1.0e-9] - f[-1.0e-9]) <= 2.0e-9 * COEFFS.k_c
    assert f[0.0] == 0.0
    assert abs(f[L0 + 1.0e-9] - f[L0 - 1.0e-9]) <= 2.0e-9 * COEFFS.k_nt2
    assert f[L0] == pytest.approx(-COEFFS.k_nt1 * L0, rel=1e-12)
    # signs: repulsion when overlapping, attraction when open
    assert f[-2.0e-5] > 0.0 and f[0.3e-3] < 0.0 and f[L0 + 2.0e-4] < 0.0

    # F = -dE/dr by central differences of the energies LIGGGHTS reported
    n0 = len(BRANCH_GAPS)
    for k, centre in enumerate(FD_CENTRES):
        lo, hi = n0 + 2 * k, n0 + 2 * k + 1
        dedr = (eng[hi] - eng[lo]) / (g_actual[hi] - g_actual[lo])
        assert -dedr == pytest.approx(float(link_force(centre, COEFFS)), rel=1e-6), centre


def test_free_link_k_nt1_zero(run_beads):
    coeffs = LinkCoeffs(k_nt1=0.0, k_nt2=5.0e5, l0=L0, k_c=2.0e6)
    beads = grid_of_pairs([-1.0e-5, 0.5e-3, L0 + 1.0e-4])
    run = run_beads(beads, coeffs=coeffs)
    forces = assert_forces(run, beads, coeffs)
    assert np.all(forces[2:4] == 0.0)   # the free range carries no force


# --- linked beads feel only the link; other pairs keep their contacts -------------------------

def contact_scene():
    """Straddling x = 0 (the boundary of a 2-rank split): a linked pair overlapping by
    1e-5 m, an unlinked pair with the same overlap, and a 4-bead chain whose beads 1 and 4
    overlap by 1e-5 m (a 1-4 special pair, which must collide)."""
    h = 0.5 * (D0 - 1.0e-5)
    linked = make_beads([[-h, -6e-3, 0.0], [h, -6e-3, 0.0]], bonds=[(1, 2)])
    unlinked = join(make_beads([[-h, 0.0, 0.0]]), make_beads([[h, 0.0, 0.0]]))
    y = 4.0e-3
    side = D0 + 0.5e-3
    chain = make_beads([[-h, y, 0.0], [-h, y + side, 0.0], [h, y + side, 0.0], [h, y, 0.0]],
                       bonds=[(1, 2), (2, 3), (3, 4)])
    return join(linked, unlinked, chain)


@pytest.mark.parametrize("nprocs", [1, 2])
def test_linked_beads_get_no_contact(run_beads, nprocs):
    beads = contact_scene()
    run = run_beads(beads, nprocs=nprocs, procs="2 1 1" if nprocs == 2 else "* * *")
    forces = assert_forces(run, beads, k_n=K_N)
    overlap = D0 - (beads.x[1, 0] - beads.x[0, 0])
    # linked pair: only the link's k_c (2e6 N/m), no contact on top
    assert forces[0, 0] == pytest.approx(-COEFFS.k_c * overlap, rel=1e-10)
    # unlinked pair: the contact, 10 N at k_n = 1e6 N/m and 1e-5 m
    assert forces[2, 0] == pytest.approx(-K_N * overlap, rel=1e-10)
    assert abs(forces[2, 0]) == pytest.approx(10.0, rel=1e-6)
    # chain beads 1 and 4 (i, i+3) collide: bead 1 feels the contact along x
    assert forces[4, 0] == pytest.approx(-K_N * overlap, rel=1e-10)
    # every pair straddles x = 0, the boundary between the two subdomains
    assert np.all(beads.x[[0, 2, 4, 5], 0] < 0.0) and np.all(beads.x[[1, 3, 6, 7], 0] > 0.0)


@pytest.mark.parametrize("neighbor, newton_pair", [("nsq", "off"), ("bin", "on"), ("nsq", "on")])
def test_exclusion_in_the_other_granular_builds(run_beads, neighbor, newton_pair):
    # test_linked_beads_get_no_contact covers granular_bin_no_newton; these are the nsq builds
    # and the newton-on builds (which pair gran allows only without contact history)
    beads = contact_scene()
    run = run_beads(beads, nprocs=2, procs="2 1 1", neighbor=neighbor, newton_pair=newton_pair,
                    tangential="no_history")
    assert_forces(run, beads, k_n=K_N)


def test_newton_bond_on_and_off_agree(run_beads):
    beads = contact_scene()
    off = run_beads(beads, nprocs=2, procs="2 1 1", subdir="off", newton_bond="off")
    on = run_beads(beads, nprocs=2, procs="2 1 1", subdir="on", newton_bond="on")
    f_off = dump_forces(off.workdir)[["fx", "fy", "fz"]].to_numpy()
    f_on = dump_forces(on.workdir)[["fx", "fy", "fz"]].to_numpy()
    np.testing.assert_allclose(f_on, f_off, rtol=1e-12, atol=1e-15)
    assert_forces(on, beads, k_n=K_N)


# --- damping ----------------------------------------------------------------------------------

def test_damping_uses_the_active_branch_stiffness(run_beads):
    coeffs = LinkCoeffs(k_nt1=50.0, k_nt2=5.0e5, l0=L0, k_c=2.0e6, beta=0.3)
    beads = grid_of_pairs([-1.0e-5, 0.5e-3, L0 + 1.0e-4, 0.2e-3])
    rng = np.random.default_rng(3)
    beads.v = rng.uniform(-0.05, 0.05, size=beads.x.shape)
    run = run_beads(beads, coeffs=coeffs, contact=False)
    assert_forces(run, beads, coeffs)
    # the dashpot is there: the undamped law differs
    undamped = reference_forces(beads, LinkCoeffs(50.0, 5.0e5, L0, 2.0e6))
    got = dump_forces(run.workdir)[["fx", "fy", "fz"]].to_numpy()
    assert np.max(np.abs(got - undamped)) > 1e-3 * np.max(np.abs(undamped))
    # compute bond/local reports the damped force too
    links = dump_links(run.workdir)
    a, b = beads.bonds[0]
    dx = beads.x[a - 1] - beads.x[b - 1]
    assert links.loc[(a, b), "force"] == pytest.approx(got[a - 1] @ dx / np.linalg.norm(dx),
                                                       rel=1e-10)


# --- parallel: the same trajectory on 1 and 2 ranks ------------------------------------------

def moving_chain(n=8):
    """A zig-zag chain across x = 0 with links on every branch, drifting in +x."""
    rng = np.random.default_rng(11)
    gaps = np.array([-1.0e-5, 0.4e-3, L0 + 2.0e-5, 0.1e-3, -5.0e-6, 0.8e-3, 0.5e-3])[:n - 1]
    x = [np.array([-7.0e-3, 0.0, 0.0])]
    for k, g in enumerate(gaps):
        angle = np.radians(30.0 if k % 2 == 0 else -30.0)
        x.append(x[-1] + (D0 + g) * np.array([np.cos(angle), np.sin(angle), 0.0]))
    v = rng.uniform(-0.05, 0.05, size=(n, 3)) + np.array([2.0, 0.0, 0.0])
    return make_beads(np.array(x), bonds=[(k, k + 1) for k in range(1, n)], v=v)


def test_same_trajectory_on_one_and_two_ranks(run_beads):
    beads = moving_chain()
    assert beads.x[0, 0] < 0.0 < beads.x[-1, 0]
    coeffs = LinkCoeffs(k_nt1=50.0, k_nt2=5.0e5, l0=L0, k_c=2.0e6, beta=0.1)
    runs = [run_beads(beads, coeffs=coeffs, nprocs=n, subdir=f"np{n}",
                      procs="2 1 1" if n == 2 else "* * *", dt=2.0e-7, body="run 4000",
                      every=4000)
            for n in (1, 2)]
    one, two = (dump_forces(r.workdir) for r in runs)
    x_end = one["x"].to_numpy()
    assert np.all(x_end - beads.x[:, 0] > 1.0e-3)              # the chain drifted by > 1 mm
    assert np.any((beads.x[:, 0] < 0.0) & (x_end > 0.0))       # beads changed subdomain
    assert "communication cutoff raised" in runs[1].output
    # tolerance: 1e-12 m in position (1e-9 of a bead diameter), 1e-9 m/s in velocity
    np.testing.assert_allclose(two[["x", "y", "z"]], one[["x", "y", "z"]], rtol=0, atol=1e-12)
    np.testing.assert_allclose(two[["vx", "vy", "vz"]], one[["vx", "vy", "vz"]], rtol=0,
                               atol=1e-9)


def test_link_beyond_the_ghost_cutoff_is_a_clear_error(fail_beads):
    # a link stretched to 12 mm across the subdomain boundary: its partner is no ghost
    errors = fail_beads(pair_at(10.0e-3, 0.0, 0.0), nprocs=2, procs="2 1 1")
    assert re.search(r"^ERROR on proc \d: Bond atoms \d \d missing on proc \d at step 0",
                     errors, re.MULTILINE)


# --- restart and data files -------------------------------------------------------------------

def bond_coeffs_in(data_text):
    """The values of the first Bond Coeffs line of a data file."""
    line = data_text.split("Bond Coeffs")[1].strip().splitlines()[0].split()
    assert line[5] == "damping"
    return [float(v) for v in line[1:5] + line[6:7]]


def restart_deck(restart, body, **options):
    """A deck that continues from `restart`, with no bond_style/bond_coeff: they come from it."""
    text = deck(None, read=f"read_restart   {restart}", **options, body=body)
    return ("units          si\n"
            f"read_restart   {restart}\nnewton         off off\ncommunicate    single vel yes\n"
            + text.split(f"{restart}\n")[1])


def test_restart_and_data_file_round_trip(run_beads, run_deck, tmp_path):
    # undamped: a velocity-dependent force is evaluated with full-step velocities at the setup
    # of a run and with half-step ones inside it (velocity Verlet), so only without damping
    # does a split run repeat an uninterrupted one to round-off
    beads = moving_chain()
    coeffs = LinkCoeffs(k_nt1=50.0, k_nt2=5.0e5, l0=L0, k_c=2.0e6)
    whole = run_beads(beads, coeffs=coeffs, subdir="whole", dt=2.0e-7, body="run 2000",
                      every=1000)
    first = run_beads(beads, coeffs=coeffs, subdir="split", dt=2.0e-7, every=1000,
                      body="run 1000\nwrite_restart  half.restart\nwrite_data     half.data")
    data_text = (first.workdir / "half.data").read_text()
    links_first = dump_links(first.workdir)   # at step 1000, before the second half overwrites
    assert bond_coeffs_in(data_text) == [coeffs.k_nt1, coeffs.k_nt2, coeffs.l0, coeffs.k_c, 0.0]

    rest = run_deck(restart_deck("half.restart", "run 1000", dt=2.0e-7, every=1000),
                    subdir="split")
    end_whole, end_split = dump_forces(whole.workdir), dump_forces(rest.workdir)
    assert end_split.index.tolist() == end_whole.index.tolist()
    np.testing.assert_allclose(end_split[["x", "y", "z"]], end_whole[["x", "y", "z"]],
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(end_split[["vx", "vy", "vz"]], end_whole[["vx", "vy", "vz"]],
                               rtol=0, atol=1e-9)

    # the data file: bond_style before read_data, coefficients from its Bond Coeffs section.
    # With per-atom masses it has no Masses section (patches/0005). Its velocities have
    # 6 digits only, so compare the link forces, which depend on the positions alone
    assert "\nMasses\n" not in data_text
    (tmp_path / "fromdata").mkdir()
    (tmp_path / "fromdata" / "half.data").write_text(data_text)
    text = deck(None, read="bond_style     chain/link\nread_data      half.data", contact=False)
    links_data = dump_links(run_deck(text, subdir="fromdata").workdir)
    np.testing.assert_allclose(links_data[["eng", "force"]], links_first[["eng", "force"]],
                               rtol=1e-12, atol=1e-20)


def test_restart_keeps_damping_and_every_coefficient(run_beads, run_deck):
    coeffs = LinkCoeffs(k_nt1=12.5, k_nt2=3.0e5, l0=0.75e-3, k_c=1.5e6, beta=0.25)
    run_beads(pair_at(0.5e-3, 0.0, 0.0), coeffs=coeffs, subdir="r", body="write_restart a.rst")
    again = run_deck(restart_deck("a.rst", "run 0\nwrite_data     b.data"), subdir="r")
    assert bond_coeffs_in((again.workdir / "b.data").read_text()) == [
        coeffs.k_nt1, coeffs.k_nt2, coeffs.l0, coeffs.k_c, coeffs.beta]


# --- checks and errors --------------------------------------------------------------------------

@pytest.mark.parametrize("coeff, message", [
    ("bond_coeff 1 50 5e5 0.001", "expected 'bond_coeff N k_nt1 k_nt2 l0 k_c [damping beta]'"),
    ("bond_coeff 1 50 5e5 0.001 2e6 0.1", "expected 'bond_coeff N k_nt1 k_nt2 l0 k_c"),
    ("bond_coeff 1 50 5e5 0.001 2e6 damp 0.1", "unknown keyword 'damp'"),
    ("bond_coeff 1 -1 5e5 0.001 2e6", "k_nt1 must be >= 0 N/m"),
    ("bond_coeff 1 50 0 0.001 2e6", "k_nt2 must be > 0 N/m"),
    ("bond_coeff 1 50 5e5 -0.001 2e6", "l0 must be >= 0 m"),
    ("bond_coeff 1 50 5e5 0.001 -2e6", "k_c must be > 0 N/m"),
    ("bond_coeff 1 50 5e5 0.001 2e6 damping -0.1", "damping beta must be >= 0"),
])
def test_bad_coefficients(fail_beads, coeff, message):
    errors = fail_beads(pair_at(0.5e-3, 0.0, 0.0), body=f"{coeff}\nrun 0")
    assert "bond_coeff" in errors and "chain/link" in errors
    assert message in errors


def test_damping_needs_ghost_velocities(fail_beads):
    coeffs = LinkCoeffs(50.0, 5.0e5, L0, 2.0e6, beta=0.1)
    errors = fail_beads(pair_at(0.5e-3, 0.0, 0.0), coeffs=coeffs, contact=False,
                        comm="communicate    single vel no")
    assert "Bond style chain/link with damping beta > 0 requires ghost velocities" in errors
    assert "communicate single vel yes" in errors


def test_linked_beads_must_have_special_weight_zero(fail_beads):
    errors = fail_beads(pair_at(0.5e-3, 0.0, 0.0), special="1 1 1")
    assert "requires special_bonds weight 0 for linked beads" in errors


def test_fractional_special_weight_is_refused_by_pair_gran(fail_beads):
    errors = fail_beads(pair_at(0.5e-3, 0.0, 0.0), special="0 0.5 1")
    assert "Pair granular with bonds requires special_bonds weights of 0" in errors


def test_atom_style_without_radius(tmp_path, liggghts_binary):
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "data.mol").write_text(
        "x\n\n2 atoms\n1 bonds\n1 atom types\n1 bond types\n\n"
        "-0.01 0.01 xlo xhi\n-0.01 0.01 ylo yhi\n-0.01 0.01 zlo zhi\n\nMasses\n\n1 3.3e-5\n\n"
        "Atoms\n\n1 1 1 0.0 0.0 0.0\n2 1 1 0.0025 0.0 0.0\n\nBonds\n\n1 1 1 2\n")
    text = ("units si\natom_style molecular\nboundary f f f\nread_data data.mol\n"
            "bond_style chain/link\nbond_coeff 1 50 5e5 0.001 2e6\nfix i all nve\nrun 0\n")
    errors = run_failing(tmp_path / "run", text, binary=liggghts_binary)
    assert "Bond style chain/link requires per-atom radius and mass" in errors
    assert "atom_style hybrid granular molecular" in errors


def test_atom_style_without_bonds(tmp_path, liggghts_binary):
    text = ("units si\natom_style granular\nboundary f f f\n"
            "region b block -0.01 0.01 -0.01 0.01 -0.01 0.01 units box\ncreate_box 1 b\n"
            "bond_style chain/link\n")
    errors = run_failing(tmp_path / "run", text, binary=liggghts_binary)
    assert "Bond_style command when no bonds allowed" in errors


def test_time_step_and_stretch_warnings(run_beads):
    beads = join(pair_at(0.5e-3, 0.0, 0.0),
                 pair_at(L0 + 0.3 * D0, 6e-3, 0.0))   # beyond l0 + 0.25*d
    m_eff = 0.5 * float(bead_mass(D0))
    dt_k_c = 0.2 * np.sqrt(m_eff / COEFFS.k_c)
    dt_k_nt2 = 0.2 * np.sqrt(m_eff / COEFFS.k_nt2)
    assert dt_k_c < dt_k_nt2
    # between the two limits: a warning for k_c and for kn (1e6), none for k_nt2
    run = run_beads(beads, dt=0.5 * (dt_k_c + dt_k_nt2), body="run 1")
    assert "exceeds 0.2*sqrt(m_eff/k)" in run.output
    assert "for k_c = 2e+06 N/m" in run.output
    assert "for kn (property/global) = 1e+06 N/m" in run.output
    assert "for k_nt2" not in run.output
    warnings = [line for line in run.output.splitlines() if "link 3-4 has gap" in line]
    assert len(warnings) == 1      # once per run, though both steps see the stretched link
    quiet = run_beads(pair_at(0.5e-3, 0.0, 0.0), subdir="quiet", dt=0.5 * dt_k_c)
    assert "exceeds" not in quiet.output and "has gap" not in quiet.output
