"""angle_style chain/flex against an independent numpy version of the seed's eqs. 16-25.

Most tests share one data file of many independent triplets (each on its own grid site), run once
with `run 0`: angles on both sides of theta0 and next to it, random geometries, straight and folded
triplets, and damped triplets with velocities.
"""
import re

import numpy as np
import pytest

import flex_reference as ref
from flexchain_tools.running.liggghts import LiggghtsError

# angle types: (k_theta N/rad, theta0 deg, damping)
TYPES = {1: (10.0, 140.0, 0.0), 2: (5.0, 180.0, 0.0), 3: (20.0, 140.0, 0.8)}
COEFFS = [f"{t} {k:g} {th:g}" + (f" damping {b:g}" if b else "") for t, (k, th, b) in TYPES.items()]
SPACING = 0.01         # m between triplet centres: the triplets never interact
COMM_CUTOFF = 0.008    # m, two link lengths: newton_bond off stores an angle with each of its atoms


def make_row(kind, atype, r1, r2, vel=None):
    """A triplet row (kind, type, x1, x0, x2, v1, v0, v2) centred at the origin."""
    vel = np.zeros((3, 3)) if vel is None else vel
    return (kind, atype, r1, np.zeros(3), r2, *vel)


def build_triplets(seed=3):
    """The rows of the shared data file."""
    rng = np.random.default_rng(seed)
    rows = []

    def add(*args):
        rows.append(make_row(*args))

    # both sides of theta0 = 140 deg, and next to it
    for theta in (20, 60, 100, 130, 139, 140 - 1e-6, 140 + 1e-6, 141, 160, 179, 180):
        add("sweep", 1, *ref.triplet(theta, 0.0025, 0.0022, ref.random_orientation(rng)))
    # random geometries: lengths in [2, 3] mm (the link range), any angle
    for _ in range(60):
        theta = rng.uniform(3.0, 179.0)
        lengths = rng.uniform(0.002, 0.003, size=2)
        add("random", 1, *ref.triplet(theta, *lengths, ref.random_orientation(rng)))
    # theta0 = 180: exactly straight (no plane, no force), nearly straight, bent
    add("straight", 2, np.array([0.0025, 0.0, 0.0]), np.array([-0.0021, 0.0, 0.0]))
    for theta in (180 - 1e-7, 179.9, 170.0):
        add("straight", 2, *ref.triplet(theta, 0.0025, 0.0021, ref.random_orientation(rng)))
    # folded: exactly collinear on one side, and sin(theta) = 1e-9 (below the 1e-6 guard)
    add("folded", 1, np.array([0.0025, 0.0, 0.0]), np.array([0.002, 0.0, 0.0]))
    add("folded", 1, *ref.triplet(np.degrees(1e-9), 0.0025, 0.002, ref.random_orientation(rng)))
    # a zero-length branch (two beads on the same spot) has no angle either
    add("folded", 1, np.zeros(3), np.array([0.0, 0.0021, 0.0]))
    # damped, with random bead velocities of a few cm/s to 1 m/s
    for _ in range(20):
        theta = rng.uniform(60.0, 175.0)
        vel = rng.normal(scale=rng.choice([0.03, 0.3, 1.0]), size=(3, 3))
        add("damped", 3, *ref.triplet(theta, *rng.uniform(0.002, 0.003, 2),
                                      ref.random_orientation(rng)), vel)
    # damped, closing and opening in the plane: x1 moves along -u1 or +u1
    for sign, speed in ((-1, 0.05), (+1, 0.05), (+1, 50.0)):
        r1, r2 = ref.triplet(120.0, 0.0025, 0.0025)
        u1 = np.array([0.0, -1.0, 0.0])   # r1 = +x, r2 in the upper half plane: opening is -y
        add("damped-plane", 3, r1, r2, np.array([sign * speed * u1, np.zeros(3), np.zeros(3)]))
    return rows


TRIPLETS = build_triplets()


def layout(rows):
    """Positions, velocities, angles of the rows, centres on a 5 x 5 x n grid around 0."""
    n = len(rows)
    grid = np.array([(i % 5, (i // 5) % 5, i // 25) for i in range(n)], dtype=float)
    centres = (grid - [2, 2, (n - 1) // 50]) * SPACING
    x, v, angles = [], [], []
    for i, (_, atype, r1, r0, r2, v1, v0, v2) in enumerate(rows):
        c = centres[i]
        x += [c + r1, c + r0, c + r2]
        v += [v1, v0, v2]
        angles.append((atype, 3 * i + 1, 3 * i + 2, 3 * i + 3))
    half = np.abs(centres).max() + SPACING
    return np.array(x), np.array(v), angles, (-half, half)


def write_triplets(workdir, rows=TRIPLETS, name="data.triplets"):
    x, v, angles, box = layout(rows)
    ref.write_data(workdir / name, x, angles, len(TYPES), box, velocities=v)
    return name


@pytest.fixture
def triplet_run(run_deck, tmp_path):
    """run(subdir, nprocs=1, **deck args) -> (DeckRun, frame at step 0)"""

    def run(subdir="run", nprocs=1, rows=TRIPLETS, **deck_args):
        workdir = tmp_path / subdir
        workdir.mkdir(parents=True, exist_ok=True)
        data = write_triplets(workdir, rows)
        deck_args.setdefault("comm_cutoff", COMM_CUTOFF)
        result = run_deck(ref.deck(data, COEFFS, **deck_args), nprocs=nprocs, subdir=subdir)
        return result, ref.read_dump(workdir / "dump.flex")[0]

    return run


def per_triplet(frame, rows=TRIPLETS):
    """Arrays (n, 3, 3) of positions, velocities, forces per triplet, ordered (x1, x0, x2)."""
    ids = np.arange(1, 3 * len(rows) + 1)
    shape = (len(rows), 3, 3)
    return (ref.vectors(frame, ids, "").reshape(shape), ref.vectors(frame, ids, "v").reshape(shape),
            ref.vectors(frame, ids, "f").reshape(shape), frame.loc[ids, "mass"].to_numpy()
            .reshape(len(rows), 3))


def reference_forces(x, v, m, rows=TRIPLETS):
    """The reference (n, 3, 3) forces of all non-folded rows (folded rows: zero)."""
    out = np.zeros_like(x)
    for i, row in enumerate(rows):
        if row[0] == "folded":
            continue
        k, theta0, beta = TYPES[row[1]]
        f = ref.flex_forces(x[i, 0], x[i, 1], x[i, 2], k, theta0, beta,
                            velocities=tuple(v[i]), masses=tuple(m[i]))
        out[i] = np.array(f)
    return out


def kinds(*names, rows=TRIPLETS):
    return np.array([row[0] in names for row in rows])


@pytest.fixture(scope="module")
def serial(tmp_path_factory, liggghts_binary):
    """The shared data file, run 0 on 1 rank with newton off off and per-atom energies."""
    from flexchain_tools.running.liggghts import run_liggghts

    workdir = tmp_path_factory.mktemp("flex_serial")
    data = write_triplets(workdir)
    (workdir / "in.deck").write_text(ref.deck(data, COEFFS, comm_cutoff=COMM_CUTOFF, peatom=True))
    output = run_liggghts(workdir / "in.deck", workdir, binary=liggghts_binary, timeout=600)
    frame = ref.read_dump(workdir / "dump.flex")[0]
    return output, frame


# --- forces against the reference ----------------------------------------------------------------

def test_forces_match_reference_on_both_sides_of_theta0(serial):
    _, frame = serial
    x, v, f, m = per_triplet(frame)
    expected = reference_forces(x, v, m)
    scale = np.array([TYPES[row[1]][0] for row in TRIPLETS]) * np.pi   # k_theta*pi bounds |df|
    elastic = ~kinds("damped", "damped-plane")
    err = np.abs(f - expected).max(axis=(1, 2)) / scale
    assert err[elastic].max() < 1e-12, [(TRIPLETS[i][0], err[i]) for i in np.argsort(err)[-3:]]
    # the damped reference takes dtheta/dt by a finite difference: 1e-7 relative displacement
    assert err[~elastic].max() < 1e-7


def test_no_force_at_or_above_theta0_and_continuous_at_the_switch(serial):
    _, frame = serial
    x, _, f, _ = per_triplet(frame)
    theta = np.degrees(ref.flex_angle(x[:, 0], x[:, 1], x[:, 2]))
    theta0 = np.array([TYPES[row[1]][1] for row in TRIPLETS])
    undamped = ~kinds("damped", "damped-plane", "folded")
    free = undamped & (theta >= theta0)
    assert free.sum() >= 10 and np.all(f[free] == 0.0)
    bent = undamped & (theta < theta0)
    assert bent.sum() >= 40 and np.all(np.abs(f[bent]).max(axis=(1, 2)) > 0)
    # 1e-6 deg below theta0: |f1| + |f2| = df = k_theta*dtheta (the split weights add to 1)
    sweep = [i for i, row in enumerate(TRIPLETS) if row[0] == "sweep"]
    just_below = sweep[5]
    assert theta[just_below] == pytest.approx(140 - 1e-6, abs=1e-9)
    magnitude = np.linalg.norm(f[just_below, 0]) + np.linalg.norm(f[just_below, 2])
    assert magnitude == pytest.approx(10.0 * np.radians(1e-6), rel=1e-6)
    assert np.all(f[sweep[6]] == 0.0)


def test_forces_open_the_angle(serial):
    """Each bead's force has a positive component along the gradient of theta w.r.t. that bead."""
    _, frame = serial
    x, _, f, _ = per_triplet(frame)
    theta = ref.flex_angle(x[:, 0], x[:, 1], x[:, 2])
    # (the straight rows sit within 1e-9 rad of the kink of theta at 180 deg: no finite difference)
    active = (np.abs(f).max(axis=(1, 2)) > 0) & ~kinds("straight")
    assert active.sum() >= 40
    h = 1e-9
    for bead in range(3):
        grad = np.zeros((len(x), 3))
        for k in range(3):
            plus, minus = x.copy(), x.copy()
            plus[:, bead, k] += h
            minus[:, bead, k] -= h
            grad[:, k] = (ref.flex_angle(*plus.transpose(1, 0, 2))
                          - ref.flex_angle(*minus.transpose(1, 0, 2))) / (2 * h)
        rate = np.einsum("nk,nk->n", f[:, bead], grad)
        assert np.all(rate[active] > 0), (bead, theta[active][rate[active] <= 0])


def test_seed_direction_as_printed_would_close_the_angle():
    """The sign correction is needed: (r1 x r2) x r1 points towards r2, i.e. it decreases theta."""
    r1, r2 = ref.triplet(100.0, 0.0025, 0.0022)
    printed = np.cross(np.cross(r1, r2), r1)
    h = 1e-7 * 0.0025 / np.linalg.norm(printed)
    before = ref.flex_angle(r1, np.zeros(3), r2)
    after = ref.flex_angle(r1 + h * printed, np.zeros(3), r2)
    assert after < before


def test_bent_triplet_opens_in_a_run(run_deck, tmp_path):
    rows = [make_row("sweep", 1, *ref.triplet(100.0, 0.0025, 0.0022))]
    x, v, angles, box = layout(rows)
    (tmp_path / "run").mkdir()
    ref.write_data(tmp_path / "run" / "data.one", x, angles, len(TYPES), box, velocities=v)
    # a soft stop, so that the beads move by far less than a link in 400 steps
    run_deck(ref.deck("data.one", COEFFS, before_run="angle_coeff 1 0.01 140", run="run 400",
                      dump_every=100), subdir="run")
    frames = ref.read_dump(tmp_path / "run" / "dump.flex")
    theta = [np.degrees(ref.flex_angle(*per_triplet(frames[s], rows)[0][0])) for s in sorted(frames)]
    assert theta[0] == pytest.approx(100.0, abs=1e-9)
    assert np.all(np.diff(theta) > 0), theta
    assert theta[-1] > 100.5


# --- conservation in one configuration ------------------------------------------------------------

def test_net_force_and_moment_vanish_at_random_geometries(serial):
    _, frame = serial
    x, _, f, _ = per_triplet(frame)
    fmax = np.abs(f).max(axis=(1, 2))
    assert (fmax > 0).sum() >= 60
    net = f.sum(axis=1)
    assert np.all(np.abs(net).max(axis=1) <= 1e-14 * fmax)
    rng = np.random.default_rng(11)
    for point in (np.zeros(3), rng.uniform(-0.05, 0.05, 3), x[0, 1]):
        moment = np.cross(x - point, f).sum(axis=1)
        lever = np.abs(x - point).max()
        assert np.all(np.abs(moment).max(axis=1) <= 1e-13 * lever * fmax)
    # about the centre, the two moments have the same size |df|*|r1||r2|/(|r1|+|r2|)
    m1 = np.cross(x[:, 0] - x[:, 1], f[:, 0])
    m2 = np.cross(x[:, 2] - x[:, 1], f[:, 2])
    np.testing.assert_allclose(m1, -m2, rtol=0, atol=1e-12 * 0.003 * fmax.max())


# --- energy --------------------------------------------------------------------------------------

def test_energy_is_the_penalty_at_fixed_link_lengths(serial):
    output, frame = serial
    x, _, f, _ = per_triplet(frame)
    k = np.array([TYPES[row[1]][0] for row in TRIPLETS])
    theta0 = np.array([TYPES[row[1]][1] for row in TRIPLETS])
    not_folded = ~kinds("folded")
    energy = np.where(not_folded, ref.flex_energy(x[:, 0], x[:, 1], x[:, 2], k, theta0), 0.0)
    total = float(re.search(r"^EANGLE (\S+)", output, re.MULTILINE).group(1))
    assert energy.sum() > 0
    assert total == pytest.approx(energy.sum(), rel=1e-12)
    ids = np.arange(1, 3 * len(TRIPLETS) + 1)
    per_atom = frame.loc[ids, "c_peatom"].to_numpy().reshape(len(TRIPLETS), 3).sum(axis=1)
    np.testing.assert_allclose(per_atom, energy, rtol=1e-12, atol=1e-18)

    # The moment of f1 about the centre is -dE/dphi for a rotation of branch 1 in the bending
    # plane at fixed |r1|: the energy is the potential of the force at fixed link lengths.
    h = 1e-6
    theta = ref.flex_angle(x[:, 0], x[:, 1], x[:, 2])
    elastic = [i for i, row in enumerate(TRIPLETS)
               if row[0] in ("sweep", "random") and theta[i] < np.radians(140) - 100 * h]
    assert len(elastic) >= 40
    for i in elastic:
        x1, x0, x2 = x[i]
        normal = np.cross(x1 - x0, x2 - x0)
        normal /= np.linalg.norm(normal)
        e = [ref.flex_energy(x0 + ref.rotation(normal, s * h) @ (x1 - x0), x0, x2, 10.0, 140.0)
             for s in (1, -1)]
        torque = np.cross(x1 - x0, f[i, 0]) @ normal
        assert torque == pytest.approx(-(e[0] - e[1]) / (2 * h), rel=1e-6)


# --- degenerate triplets -------------------------------------------------------------------------

def test_folded_triplets_get_no_force_no_nan_and_are_counted(serial):
    output, frame = serial
    assert np.isfinite(frame.to_numpy()).all()
    _, _, f, _ = per_triplet(frame)
    folded = kinds("folded")
    assert folded.sum() == 3 and np.all(f[folded] == 0.0)
    warnings = re.findall(r"WARNING: angle chain/flex: skipped (\d+) folded triplet", output)
    assert warnings == ["3"]


def test_straight_triplet_with_theta0_180(serial):
    _, frame = serial
    x, v, f, m = per_triplet(frame)
    straight = np.flatnonzero(kinds("straight"))
    assert np.all(f[straight[0]] == 0.0)             # exactly straight: theta = 180 = theta0
    nearly = straight[1]                             # 1e-7 deg: df = 5 N/rad * 1.7e-9 rad
    magnitude = np.linalg.norm(f[nearly, 0]) + np.linalg.norm(f[nearly, 2])
    assert magnitude == pytest.approx(5.0 * np.radians(1e-7), rel=1e-5)
    np.testing.assert_allclose(f[straight], reference_forces(x, v, m)[straight], rtol=0,
                               atol=1e-12 * 5.0)


# --- damping -------------------------------------------------------------------------------------

def test_damping_resists_the_rate_and_never_closes(serial):
    _, frame = serial
    x, v, f, m = per_triplet(frame)
    closing, opening, fast = np.flatnonzero(kinds("damped-plane"))
    k, theta0, _ = TYPES[3]
    elastic = ref.flex_forces(*x[closing], k, theta0)[0]
    # same geometry in the three rows: closing pushes harder, opening less, fast opening not at all
    assert np.linalg.norm(f[closing, 0]) > np.linalg.norm(elastic) > np.linalg.norm(f[opening, 0])
    assert np.linalg.norm(f[opening, 0]) > 0
    assert np.all(f[fast] == 0.0)


# --- settings ------------------------------------------------------------------------------------

def test_newton_bond_on_off_and_two_ranks_give_the_same_forces(serial, triplet_run):
    _, reference_frame = serial
    _, _, f_ref, _ = per_triplet(reference_frame)
    crossing = 0
    for newton, nprocs in (("off on", 1), ("off off", 2), ("off on", 2)):
        _, frame = triplet_run(f"newton_{newton.replace(' ', '_')}_{nprocs}", nprocs=nprocs,
                               newton=newton, processors="2 1 1" if nprocs == 2 else None)
        x, _, f, _ = per_triplet(frame)
        np.testing.assert_allclose(f, f_ref, rtol=0, atol=1e-14 * 20 * np.pi, err_msg=newton)
        crossing = max(crossing, int((np.ptp(np.sign(x[:, :, 0]), axis=1) > 0).sum()))
    assert crossing >= 10   # triplets that straddle the boundary between the two subdomains


def test_momentum_and_angular_momentum_are_conserved_in_free_flight(run_deck, tmp_path):
    """A bent chain of 12 beads (stock harmonic links, angles undamped and damped), no gravity."""
    rng = np.random.default_rng(5)
    n = 12
    x = [np.zeros(3)]
    direction = np.array([1.0, 0.0, 0.0])
    for i in range(n - 1):
        # each link turns by 45-75 deg out of line: theta = 105-135 deg < theta0, so stops act
        axis = np.cross(direction, rng.normal(size=3))
        direction = ref.rotation(axis, np.radians(rng.uniform(45, 75))) @ direction
        x.append(x[-1] + 0.0025 * direction)
    x = np.array(x)
    v = rng.normal(scale=0.05, size=(n, 3))
    bonds = [(1, i + 1, i + 2) for i in range(n - 1)]
    angles = [(1 if i % 2 else 3, i + 1, i + 2, i + 3) for i in range(n - 2)]
    workdir = tmp_path / "run"
    workdir.mkdir()
    ref.write_data(workdir / "data.chain", x, angles, len(TYPES), (-0.05, 0.05), bonds=bonds,
                   n_bond_types=1, velocities=v)
    # soft stops (bead speeds stay below 1 m/s), one undamped and one damped angle type
    soft = "angle_coeff 1 0.05 140\nangle_coeff 3 0.05 140 damping 0.5"
    run_deck(ref.deck("data.chain", COEFFS, bond_style="harmonic", bond_coeffs=["1 50.0 0.0025"],
                      before_run=soft, run="run 3000", dump_every=1000), subdir="run")
    frames = ref.read_dump(workdir / "dump.flex")
    assert sorted(frames) == [0, 1000, 2000, 3000]
    theta0 = np.array([TYPES[a[0]][1] for a in angles])

    def totals(frame):
        ids = frame.index.to_numpy()
        pos, vel = ref.vectors(frame, ids, ""), ref.vectors(frame, ids, "v")
        omega = frame[["omegax", "omegay", "omegaz"]].to_numpy()
        mass = frame["mass"].to_numpy()[:, None]
        inertia = 0.4 * mass * (ref.DIAMETER / 2) ** 2
        p = (mass * vel).sum(axis=0)
        spin = (inertia * omega).sum(axis=0)
        orbital = (mass * np.cross(pos, vel)).sum(axis=0)
        scale = (mass * np.abs(np.cross(pos, vel))).sum()
        thetas = np.degrees(ref.flex_angle(*(pos[[a[1] - 1 for a in angles]],
                                            pos[[a[2] - 1 for a in angles]],
                                            pos[[a[3] - 1 for a in angles]])))
        return p, orbital + spin, scale, omega, thetas

    p0, l0, scale, _, thetas0 = totals(frames[0])
    assert np.all(thetas0 < theta0)          # every stop acts at the start
    ke = [0.5 * (frames[s]["mass"].to_numpy()[:, None] * ref.vectors(frames[s], range(1, n + 1),
                                                                     "v") ** 2).sum()
          for s in sorted(frames)]
    assert abs(ke[-1] - ke[0]) > 0.01 * ke[0]   # the angles did work on the beads
    for step in sorted(frames)[1:]:
        p, l, _, omega, _ = totals(frames[step])
        assert np.all(omega == 0.0)              # angle forces act at the centres: no spin
        np.testing.assert_allclose(p, p0, rtol=0, atol=1e-12 * np.abs(frames[0]["mass"]).sum() * 0.05)
        np.testing.assert_allclose(l, l0, rtol=0, atol=1e-11 * scale)


# --- restart and data files ----------------------------------------------------------------------

RESTART_TAIL = """\
fix            integr all nve/sphere
compute        pe all pe angle
thermo_style   custom step c_pe
dump           d all custom 1 dump.flex {columns}
dump_modify    d sort id format "%d %d{floats}"
run            0
write_data     {name}.data
"""


def _tail(name):
    columns = ref.DUMP_COLUMNS
    return RESTART_TAIL.format(columns=columns, floats=" %.17g" * (len(columns.split()) - 2),
                               name=name)


def angle_coeffs_section(path):
    text = path.read_text()
    block = text.split("Angle Coeffs")[1].strip().split("\n\n")[0]
    return [line.split() for line in block.splitlines()]


def angles_section(path):
    text = path.read_text()
    block = text.split("\nAngles")[1].strip().split("\n\n")[0]
    return sorted(tuple(int(w) for w in line.split()[1:5]) for line in block.splitlines())


def test_restart_and_data_file_preserve_coefficients_and_angles(serial, run_deck, tmp_path):
    _, frame0 = serial
    _, _, f0, _ = per_triplet(frame0)
    first = tmp_path / "first"
    first.mkdir()
    data = write_triplets(first)
    run_deck(ref.deck(data, COEFFS, comm_cutoff=COMM_CUTOFF,
                      before_run="write_restart flex.restart", after_run="write_data first.data"),
             subdir="first")
    coeffs = angle_coeffs_section(first / "first.data")
    assert coeffs == [[str(t), f"{k:g}", f"{th:g}", "damping", f"{b:g}"]
                      for t, (k, th, b) in TYPES.items()]
    original_angles = angles_section(first / data)
    assert angles_section(first / "first.data") == original_angles

    comm = f"communicate single cutoff {COMM_CUTOFF} vel yes\n"
    for name, setup in (
            ("restarted", "read_restart ../first/flex.restart\natom_modify sort 0 0\n" + comm),
            ("from_data", "atom_style hybrid granular molecular\natom_modify map array sort 0 0\n"
             + comm +
             "boundary f f f\nnewton off off\nunits si\nangle_style chain/flex\n"
             "read_data ../first/first.data\n")):
        deck = setup + "neighbor 0.001 bin\ntimestep 1e-6\n" + _tail(name)
        run_deck(deck, subdir=name)
        workdir = tmp_path / name
        x, v, f, m = per_triplet(ref.read_dump(workdir / "dump.flex")[0])
        if name == "restarted":
            np.testing.assert_array_equal(f, f0)
        else:
            # LIGGGHTS 3.8 writes hybrid-style velocities with %g (6 digits): damped forces differ
            # from the first run's, so they are checked against the reference at the read velocities
            damped = kinds("damped", "damped-plane")
            np.testing.assert_array_equal(f[~damped], f0[~damped])
            np.testing.assert_allclose(f[damped], reference_forces(x, v, m)[damped], rtol=0,
                                       atol=1e-7 * 20 * np.pi)
        assert angle_coeffs_section(workdir / f"{name}.data") == coeffs, name
        assert angles_section(workdir / f"{name}.data") == original_angles, name


# --- bad input and warnings ----------------------------------------------------------------------

ONE = [make_row("sweep", 1, *ref.triplet(120.0, 0.0025, 0.0022))]


@pytest.mark.parametrize("coeff, message", [
    ("1 10", "expected 2 or 4 values after the angle type, got 1"),
    ("1 10 140 damping", "expected 2 or 4 values after the angle type, got 3"),
    ("1 10 140 damping 0.1 7", "expected 2 or 4 values after the angle type, got 5"),
    ("1 -1 140", "k_theta = -1 is out of range: it must be > 0 (N/rad)"),
    ("1 0 140", "k_theta = 0 is out of range: it must be > 0 (N/rad)"),
    ("1 abc 140", "k_theta = 'abc' is not a finite number"),
    ("1 10 0", "theta0 = 0 is out of range: it must be in (0, 180] degrees"),
    ("1 10 180.5", "theta0 = 180.5 is out of range: it must be in (0, 180] degrees"),
    ("1 10 -20", "theta0 = -20 is out of range: it must be in (0, 180] degrees"),
    ("1 10 nan", "theta0 = 'nan' is not a finite number"),
    ("1 10 140 damping -0.1", "damping = -0.1 is out of range: it must be >= 0"),
    ("1 10 140 dampng 0.1", "unknown keyword 'dampng', expected 'damping'"),
])
def test_bad_coefficients_are_clear_errors(triplet_run, coeff, message):
    with pytest.raises(LiggghtsError) as err:
        triplet_run(rows=ONE, before_run=f"angle_coeff {coeff}")
    assert "angle_coeff chain/flex" in err.value.message
    assert message in err.value.message


def test_atom_style_without_angles_is_an_error(run_deck):
    deck = ("atom_style granular\nunits si\nregion box block 0 1 0 1 0 1\ncreate_box 1 box\n"
            "angle_style chain/flex\n")
    with pytest.raises(LiggghtsError) as err:
        run_deck(deck)
    assert "Angle_style command when no angles allowed" in err.value.message


def test_damping_needs_ghost_velocities(triplet_run):
    with pytest.raises(LiggghtsError) as err:
        triplet_run(rows=ONE, vel="no")
    assert "chain/flex damping requires ghost velocities" in err.value.message
    assert "communicate single vel yes" in err.value.message


def test_missing_angle_atoms_on_a_rank_is_an_error(run_deck, tmp_path):
    """The outer bead lies beyond the ghost cutoff of the rank that owns the centre."""
    workdir = tmp_path / "run"
    workdir.mkdir()
    x = np.array([[-0.003, 0.0, 0.0], [-0.0005, 0.0, 0.0], [0.006, 0.0005, 0.0]])
    ref.write_data(workdir / "data.far", x, [(1, 1, 2, 3)], len(TYPES), (-0.01, 0.01))
    with pytest.raises(LiggghtsError) as err:
        run_deck(ref.deck("data.far", COEFFS, newton="off on", processors="2 1 1",
                          comm_cutoff=None), nprocs=2)
    assert re.search(r"Angle atoms 1 2 3 missing on proc 0", err.value.output), \
        err.value.output[-2000:]


@pytest.mark.parametrize("k_theta, warns", [(500.0, False), (1000.0, True)])
def test_time_step_warning(triplet_run, k_theta, warns):
    result, _ = triplet_run(rows=ONE, before_run=f"angle_coeff 1 {k_theta:g} 140")
    found = re.search(r"WARNING: angle chain/flex: time step (\S+) s is (\S+) x "
                      r"sqrt\(m_min/k_eff\) = (\S+) s", result.output)
    assert bool(found) == warns
    if warns:
        # k_eff = 3 k_theta / L with L = the contact distance 2 mm (shorter than both branches)
        expected = np.sqrt(ref.MASS * 0.002 / (3 * k_theta))
        assert float(found.group(3)) == pytest.approx(expected, rel=1e-5)


def test_worked_example_of_the_docs(triplet_run):
    """docs/chain-flex.md: k_theta = 100 N/rad, theta0 = 140 deg, links 2.5 mm, theta = 130 deg."""
    rows = [make_row("sweep", 1, *ref.triplet(130.0, 0.0025, 0.0025))]
    result, frame = triplet_run(rows=rows, before_run="angle_coeff 1 100 140")
    _, _, f, _ = per_triplet(frame, rows)
    df = 100.0 * np.radians(10.0)                      # eqs. 21-22: 17.453 N
    assert np.linalg.norm(f[0, 0]) == pytest.approx(df / 2, rel=1e-12)   # equal links: half each
    assert np.linalg.norm(f[0, 2]) == pytest.approx(df / 2, rel=1e-12)
    # the centre: the two halves at +-(90 - 65) deg from the bisector add to df*cos(25 deg)
    assert np.linalg.norm(f[0, 1]) == pytest.approx(df * np.cos(np.radians(25.0)), rel=1e-12)
    energy = float(re.search(r"^EANGLE (\S+)", result.output, re.MULTILINE).group(1))
    assert energy == pytest.approx(0.5 * 100.0 * np.radians(10.0) ** 2 * 0.00125, rel=1e-12)
    assert (round(df, 3), round(df / 2, 3), round(df * np.cos(np.radians(25.0)), 2),
            round(energy, 6)) == (17.453, 8.727, 15.82, 0.001904)


def test_folded_count_is_reported_at_setup_and_at_the_end_of_a_run(triplet_run):
    """A folded triplet at rest for 100 steps: counted once at setup, then 100 times by the end."""
    rows = [TRIPLETS[i] for i in np.flatnonzero(kinds("folded"))[:1]] + ONE
    result, _ = triplet_run(rows=rows, run="run 100")
    warnings = re.findall(r"skipped (\d+) folded triplet evaluation\(s\) \(theta ~ 0, no bending "
                          r"plane, no force\) in steps (\d+) to (\d+)", result.output)
    assert warnings == [("1", "0", "0"), ("100", "1", "100")]
