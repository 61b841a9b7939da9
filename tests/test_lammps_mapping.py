"""The benchmark's LAMMPS cases against the seed's equations, number by number.

Each deck reads a few beads written by chain_builder.write_data_file, includes the benchmark's own
styles and coefficients (inputs/bench/lammps_model.in with lammps_case.model_variables, the seed's
values of inputs/model.settings) and holds the beads at fixed positions (no time integration:
`run N` only advances the contact history). Forces and torques are dumped at full precision and
compared with independent references of the seed's equations: contact_reference.py (eqs. 9-14),
chain_reference.py (eq. 15), flex_reference.py (eqs. 16-25). Where LAMMPS cannot express the seed
exactly, the test pins the documented difference (docs/lammps-mapping.md). The lepton case's
links (lammps_lepton) are checked against their documented energies, written here in numpy and
differentiated numerically, and against the seed's forces on either side of their switches.

LAMMPS runs from .venv-lammps (created on first use, see lammps_env).
"""
import math

import numpy as np
import pytest

import flex_reference
from chain_reference import LinkCoeffs, link_force
from contact_reference import Bead, Material, contact_mass, contact_series, normal_force
from flexchain_tools.benchmark import lammps_case, lammps_env, lammps_lepton
from flexchain_tools.measure.dump import read_snapshots
from flexchain_tools.model.chain_builder import Box, ChainSet, build_chains, write_data_file
from flexchain_tools.model.model_settings import read_model_settings
from flexchain_tools.running.liggghts import thermo_tables

MODEL = read_model_settings()
D0, L0 = MODEL["d0"], MODEL["l0"]
R = D0 / 2
MASS = lammps_case.bead_mass(MODEL)
DT = MODEL["dt"]
SEED = Material(kn=MODEL["kn"], kt=MODEL["kt"], beta_n=MODEL["beta_n"], beta_t=MODEL["beta_t"],
                mu=MODEL["mu_s"], mu_r=MODEL["mu_r"])
LINK = LinkCoeffs(MODEL["k_nt1"], MODEL["k_nt2"], MODEL["l0"], MODEL["k_c"])
R_REF = D0 + L0 / 2      # the link length of the angle table's constant stiffness
RTOL = 1e-9              # round-off only: every mapping tested here is exact by construction

HEADER = """\
units           si
atom_style      hybrid sphere angle
boundary        f f f
newton          on
comm_modify     vel yes cutoff ${comm_cutoff}
read_data       ${data}
include         ${model_file}
"""
DUMP = """\
dump            d all custom 1 dump.forces id fx fy fz tqx tqy tqz
dump_modify     d sort id format float %.17g
"""


def chain_set(positions):
    """Chains with beads at `positions` (n_chains, M, 3) in a 4 cm box (domain +-2.2 cm)."""
    positions = np.asarray(positions, dtype=float)
    return ChainSet(positions, D0, MODEL["density"], gap=0.0, l0=L0, theta0_deg=MODEL["theta0"],
                    container=Box(0.04, 0.04, 0.04), fill_height=0.0, packing=0.0, seed=0)


def run_fixed(tmp_path, positions, nsteps=0, commands="", links="table"):
    """Run the beads at fixed positions for `nsteps` with the links `links` (table or lepton);
    return {step: frame by id}."""
    write_data_file(chain_set(positions), tmp_path / "beads.data")
    variables = {"data": tmp_path / "beads.data",
                 **lammps_case.model_variables(MODEL, tmp_path, links)}
    (tmp_path / "in.deck").write_text(HEADER + commands + DUMP + f"run {nsteps}\n")
    lammps_env.run_lammps(tmp_path / "in.deck", tmp_path, variables=variables, timeout=120)
    return read_snapshots(tmp_path / "dump.forces")


def motion(atom_id, v=(0.0, 0.0, 0.0), omega=(0.0, 0.0, 0.0)):
    vx, vy, vz = (repr(float(c)) for c in v)
    wx, wy, wz = (repr(float(c)) for c in omega)
    return f"set atom {atom_id} vx {vx} vy {vy} vz {vz} omega {wx} {wy} {wz}\n"


FLOOR = "fix floor all wall/gran ${wall} zplane 0.0 NULL\n"


def vec(frame, atom_id, prefix):
    return frame.loc[atom_id, [f"{prefix}x", f"{prefix}y", f"{prefix}z"]].to_numpy(float)


def unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


# --- contacts -------------------------------------------------------------------------------

def test_normal_force_with_damping_pair_and_wall(tmp_path):
    """Eq. 10 with the dashpot 2*beta_n*sqrt(m*k_n) (m = the beads' mass, pair and wall), and the
    clamp F_n >= 0 of a pair that separates fast (limit_damping)."""
    n = unit((1.0, 2.0, 2.0))
    delta, speed, fast = 1e-6, 0.2, 1.0
    centres = {"approach": np.array([0.0, 0.0, 0.01]), "separate": np.array([0.0, 0.01, 0.01])}
    beads = []
    for centre in centres.values():
        beads += [centre + 0.5 * (D0 - delta) * n, centre - 0.5 * (D0 - delta) * n]
    beads.append(np.array([0.01, 0.0, R - delta]))          # on the floor
    commands = FLOOR + motion(1, 0.5 * speed * -n) + motion(2, 0.5 * speed * n)
    commands += motion(3, 0.5 * fast * n) + motion(4, 0.5 * fast * -n) + motion(5, (0, 0, -speed))
    frame = run_fixed(tmp_path, np.array(beads)[:, None, :], commands=commands)[0]

    a, b = Bead(x=beads[0]), Bead(x=beads[1])
    approach = normal_force(SEED, contact_mass(SEED, a, b), delta, -speed)
    wall = normal_force(SEED, contact_mass(SEED, Bead(x=beads[4])), delta, -speed)
    np.testing.assert_allclose(vec(frame, 1, "f"), approach * n, rtol=RTOL)
    np.testing.assert_allclose(vec(frame, 2, "f"), -approach * n, rtol=RTOL)
    assert normal_force(SEED, MASS, delta, fast) == 0.0 < MODEL["kn"] * delta
    np.testing.assert_allclose(vec(frame, 3, "f"), 0.0, atol=1e-12)
    np.testing.assert_allclose(vec(frame, 5, "f"), [0.0, 0.0, wall], rtol=RTOL)


def test_tangential_spring_below_coulomb_and_capped(tmp_path):
    """Eqs. 11-12 on a sliding pair and a bead sliding on the floor: k_t*s + dashpot while
    sticking, mu*F_n once sliding. LAMMPS caps spring + dashpot, ours the spring: slip starts
    up to gamma_t*|v_t| earlier, in a window of a few steps where the seed's total exceeds mu*F_n.
    The torque lever is R - delta/2 for pairs in both codes, R on a LAMMPS wall."""
    delta, slide, nsteps = 1e-6, 0.05, 25
    pair = [np.array([0.0, 0.0, 0.01 + D0 - delta]), np.array([0.0, 0.0, 0.01])]
    floor = np.array([0.01, 0.0, R - delta])
    commands = FLOOR + motion(1, (slide, 0, 0)) + motion(3, (slide, 0, 0))
    frames = run_fixed(tmp_path, np.array(pair + [floor])[:, None, :], nsteps, commands)
    steps = sorted(frames)
    assert steps == list(range(nsteps + 1))

    gamma_t = 2 * SEED.beta_t * math.sqrt(MASS * SEED.kt)
    cap = SEED.mu * SEED.kn * delta
    spring = SEED.kt * slide * DT * np.arange(nsteps + 1)      # |k_t s| at each step
    window = (spring + gamma_t * slide > cap) & (spring <= cap)
    assert 1 <= window.sum() <= 4 and spring[-1] > cap          # both regimes are covered
    for atom, other, lever in ((1, Bead(x=pair[1]), R - delta / 2), (3, None, R)):
        force, torque, _ = contact_series(SEED, Bead(x=(pair[0] if atom == 1 else floor),
                                                     v=(slide, 0, 0)), other, nsteps, DT)
        got = np.array([vec(frames[s], atom, "f") for s in steps])
        got_torque = np.array([vec(frames[s], atom, "tq") for s in steps])
        np.testing.assert_allclose(got[~window], force[~window], rtol=RTOL, atol=1e-12)
        # the window: LAMMPS at the cap, the seed's spring + dashpot above it by < gamma_t*|v|
        np.testing.assert_allclose(-got[window, 0], cap, rtol=RTOL)
        assert np.all(-force[window, 0] > cap)
        assert np.all(-force[window, 0] - cap < gamma_t * slide)
        # torque = -lever * n x F_t (n = +z: tq_y = -lever * F_x)
        np.testing.assert_allclose(got_torque[:, 1], -lever * got[:, 0], rtol=RTOL, atol=1e-15)
    # ours uses R - delta/2 on a wall too: LAMMPS's wall torque is larger by delta/(2R - delta)
    _, seed_torque, _ = contact_series(SEED, Bead(x=floor, v=(slide, 0, 0)), None, nsteps, DT)
    got_torque = np.array([vec(frames[s], 3, "tq") for s in steps])
    np.testing.assert_allclose(got_torque[~window, 1],
                               seed_torque[~window, 1] * R / (R - delta / 2), rtol=RTOL)


def rolling_moment(k_r, spin, cap, nsteps):
    """Eqs. 13-14 for a constant relative rolling spin (rad/s): the moment's magnitude at each
    step, the spring k_r*spin*t capped at `cap` (the history starts at the first step)."""
    return np.minimum(k_r * spin * DT * np.arange(nsteps + 1), cap)


def test_rolling_moment_below_and_at_the_cap(tmp_path):
    """Eqs. 13-14: k_r = k_t*R_r^2 and the cap mu_r*R_r*F_n with R_r = (R_i+R_j)/2 between beads
    and R_i on a wall, from LAMMPS's rolling sds with R_eff = R/2 (pair) and R (wall). The beads
    roll without slipping (no tangential force): a pair spinning in opposite senses, and a bead
    rolling on the floor at v = R*omega x n."""
    delta, spin, nsteps = 1e-6, 5.0, 90
    pair = [np.array([0.0, 0.0, 0.01 + D0 - delta]), np.array([0.0, 0.0, 0.01])]
    floor = np.array([0.01, 0.0, R - delta])
    omega = np.array([2 * spin, 0.0, 0.0])
    commands = (FLOOR + motion(1, omega=omega / 2) + motion(2, omega=-omega / 2)
                + motion(3, v=R * np.cross(omega, [0, 0, 1]), omega=omega))
    frames = run_fixed(tmp_path, np.array(pair + [floor])[:, None, :], nsteps, commands)
    steps = sorted(frames)

    fn = SEED.kn * delta
    k_r = SEED.kt * R**2                       # R_r = R for two equal beads and on a wall
    expected = rolling_moment(k_r, 2 * spin, SEED.mu_r * R * fn, nsteps)
    assert expected[5] < expected[-1] == SEED.mu_r * R * fn      # below the cap, then at it
    for atom, sign in ((1, -1.0), (2, 1.0), (3, -1.0)):
        torque = np.array([vec(frames[s], atom, "tq") for s in steps])
        np.testing.assert_allclose(torque[:, 0], sign * expected, rtol=RTOL, atol=1e-15)
        np.testing.assert_allclose(torque[:, 1:], 0.0, atol=1e-15)
        force = np.array([vec(frames[s], atom, "f") for s in steps])
        np.testing.assert_allclose(force[:, :2], 0.0, atol=1e-12)   # rolling, not sliding


# --- links and flex angle -------------------------------------------------------------------

# centre distances (m) on every branch of eq. 15 and at its kinks r = d0 and r = d0 + l0
LINK_LENGTHS = [(1.9e-3, 2.5123e-3), (1.99999e-3, 2.0e-3), (2.3e-3, 3.0e-3),
                (3.000001e-3, 3.2e-3), (3.45e-3, 2.71e-3)]


def link_forces(x, bonds):
    """Eq. 15 on each link of the beads x (n, 3), bonds as pairs of 0-based indices."""
    f = np.zeros_like(x)
    for i, j in bonds:
        d = x[i] - x[j]
        r = np.linalg.norm(d)
        push = float(link_force(r - D0, LINK))
        f[i] += push * d / r
        f[j] -= push * d / r
    return f


def test_link_table_on_every_branch_and_at_the_kinks(tmp_path):
    """bond_style table linear reproduces eq. 15 to round-off: the force is piecewise linear and
    its kinks r = d0 and d0 + l0 are table nodes (the nodes are LAMMPS's own grid, so its
    preliminary spline leaves them unchanged). Linked beads that overlap get no contact force."""
    chains = []
    for k, (ra, rb) in enumerate(LINK_LENGTHS):
        # slightly bent (170 deg, above theta0: no angle force), 6 mm apart
        start = np.array([-0.01, -0.015 + 0.006 * k, 0.01])
        second = start + [ra, 0.0, 0.0]
        third = second + rb * np.array([math.cos(math.radians(10)),
                                        math.sin(math.radians(10)), 0.0])
        chains.append([start, second, third])
    frame = run_fixed(tmp_path, chains)[0]

    x = np.array(chains).reshape(-1, 3)
    bonds = [(3 * k + i, 3 * k + i + 1) for k in range(len(chains)) for i in (0, 1)]
    expected = link_forces(x, bonds)
    got = np.array([vec(frame, i + 1, "f") for i in range(len(x))])
    np.testing.assert_allclose(got, expected, rtol=RTOL, atol=1e-9)
    # the overlapping linked pair (0.1 mm) would add k_n*1e-4 = 100 N if it were a contact
    assert abs(got[0, 0]) == pytest.approx(MODEL["k_c"] * 1e-4, rel=1e-9)


def test_angle_table_constant_stiffness_against_the_seeds_split(tmp_path):
    """angle_style table with K = k_theta*L_ref, L_ref = |r1||r2|/(|r1|+|r2|) at links of
    d0 + l0/2: equal to eqs. 16-25 at those links (zero at and above theta0), and the seed's
    force times L_ref/L at other link lengths (same directions). Also: beads i and i+2 that
    touch get their contact (special_bonds 0 1 1)."""
    rng = np.random.default_rng(5)
    rows = [(100.0, R_REF, R_REF), (130.0, R_REF, R_REF), (139.9, R_REF, R_REF),
            (140.0, R_REF, R_REF), (150.0, R_REF, R_REF), (175.0, R_REF, R_REF),
            (130.0, 2.0e-3, 2.0e-3), (130.0, 3.0e-3, 3.0e-3), (130.0, 2.0e-3, 3.0e-3),
            (59.9, 2.0e-3, 2.0e-3)]       # the last one: beads 1 and 3 overlap by 3 um
    chains = []
    for k, (theta, l1, l2) in enumerate(rows):
        centre = np.array([-0.015 + 0.01 * (k % 4), -0.015 + 0.01 * (k // 4), 0.01])
        r1, r2 = flex_reference.triplet(theta, l1, l2, flex_reference.random_orientation(rng))
        chains.append([centre + r1, centre, centre + r2])
    frame = run_fixed(tmp_path, chains)[0]

    ratios = []
    for k, (theta, l1, l2) in enumerate(rows):
        x = np.array(chains[k])
        got = np.array([vec(frame, 3 * k + i + 1, "f") for i in range(3)])
        got -= link_forces(x, [(0, 1), (1, 2)])
        gap13 = np.linalg.norm(x[0] - x[2]) - D0
        if gap13 < 0:   # the 1-3 contact: k_n*overlap, at rest
            push = normal_force(SEED, MASS, -gap13, 0.0) * unit(x[0] - x[2])
            got[0] -= push
            got[2] += push
        f1, f0, f2 = flex_reference.flex_forces(x[0], x[1], x[2], MODEL["k_theta"],
                                                MODEL["theta0"])
        seed = np.array([f1, f0, f2])
        scale = (R_REF / 2) / (l1 * l2 / (l1 + l2))     # L_ref / L
        np.testing.assert_allclose(got, scale * seed, rtol=RTOL, atol=1e-12)
        if theta >= MODEL["theta0"]:
            assert np.abs(got).max() < 1e-12
        ratios.append(np.linalg.norm(got[0]) / np.linalg.norm(seed[0])
                      if theta < MODEL["theta0"] else 1.0)
    # the documented differences: +25 % at 2 mm links, -16.7 % at 3 mm, +4.2 % at 2 and 3 mm
    assert ratios[6:9] == pytest.approx([1.25, 1.25 / 1.5, 1.25 / 1.2], rel=1e-9)
    assert ratios[:3] == pytest.approx([1.0] * 3, rel=1e-9)


# --- the lepton case's tether and flex lock ---------------------------------------------------

# The energies of docs/lammps-mapping.md ("The lepton case"), written here from the formulas,
# not from their Lepton text; the switch's width and offset are the case's parameters.
W_LINK = lammps_lepton.SWITCH_WIDTH * L0                                    # m
W_FLEX = lammps_lepton.SWITCH_WIDTH * math.radians(180.0 - MODEL["theta0"])  # rad
N_OFF = lammps_lepton.SWITCH_OFFSET
K_FLEX = MODEL["k_theta"] * R_REF / 2       # the table's moment stiffness k_theta*L_ref


def softplus(u):
    return np.logaddexp(0.0, u)


def tether_energy(gap):
    return (0.5 * MODEL["k_nt2"] * (W_LINK * softplus((gap - L0) / W_LINK - N_OFF))**2
            + 0.5 * MODEL["k_c"] * (W_LINK * softplus(-gap / W_LINK - N_OFF))**2)


def flex_lock_energy(x1, x0, x2):
    closing = math.radians(MODEL["theta0"]) - flex_reference.flex_angle(x1, x0, x2)
    return 0.5 * K_FLEX * (W_FLEX * softplus(closing / W_FLEX - N_OFF))**2


def chain_energy(x):
    """The lepton links and flex lock of one chain of three beads x (3, 3)."""
    gaps = [np.linalg.norm(x[1] - x[0]) - D0, np.linalg.norm(x[2] - x[1]) - D0]
    return sum(tether_energy(g) for g in gaps) + flex_lock_energy(x[0], x[1], x[2])


def numerical_forces(energy, x, h):
    """-grad energy(x) by the five-point central difference in each coordinate. The step h (m) is
    taken as the nearest power of two, so that x +- h and x +- 2h are exact: a step of 1e-10 m
    on a coordinate of 1e-2 m would otherwise be rounded by 1e-8 of itself."""
    h = 2.0 ** round(math.log2(h))
    forces = np.zeros_like(x)
    for index in np.ndindex(x.shape):
        def shifted(k):
            y = x.copy()
            y[index] += k * h
            return energy(y)
        forces[index] = -(8 * (shifted(1) - shifted(-1)) - (shifted(2) - shifted(-2))) / (12 * h)
    return forces


# The difference steps, a hundredth of a switch's width (for the lock: of an outer bead's move
# across it, w_t*|r|): the truncation error (h/w)^4 stays below the rounding of the gaps and
# angles from the positions (~1e-18 m, i.e. a relative 1e-8 of the force at this h).
H_LINK = 1e-2 * W_LINK
H_FLEX = 1e-2 * W_FLEX * R_REF


def tether_pull(gap):
    """The tether's force along the link (> 0 pushes apart), from its energy: -dE/dgap."""
    return numerical_forces(lambda g: tether_energy(g[0]), np.array([gap]), H_LINK)[0]


def assert_bead_forces_close(got, expected, rtol, atol):
    """Each bead's force vector within rtol of the expected one's size (+ atol, N)."""
    error = np.linalg.norm(got - expected, axis=1)
    assert np.all(error <= rtol * np.linalg.norm(expected, axis=1) + atol), (got, expected)


def bent_chain(k, ra, rb, theta=170.0):
    """Three beads, links ra and rb (m) at the angle theta (deg), 6 mm from the next chain."""
    start = np.array([-0.01, -0.015 + 0.006 * k, 0.01])
    second = start + [ra, 0.0, 0.0]
    t = math.radians(180.0 - theta)
    return [start, second, second + rb * np.array([math.cos(t), math.sin(t), 0.0])]


# gaps (m) on both sides of the tether's switches: its centre l0 + n*w beyond the free range,
# -n*w at contact; the free range's middle and ends
LOCK = L0 + N_OFF * W_LINK
TOUCH = -N_OFF * W_LINK
TETHER_GAPS = [(0.5 * L0, L0), (LOCK - 3 * W_LINK, LOCK - W_LINK), (LOCK, LOCK + W_LINK),
               (LOCK + 3 * W_LINK, LOCK + 20 * W_LINK), (0.0, TOUCH + 3 * W_LINK),
               (TOUCH, TOUCH - 3 * W_LINK)]


def test_lepton_tether_is_its_energy_and_the_seeds_lock_moved_beyond_l0(tmp_path):
    """bond_style lepton with lammps_lepton's tether: LAMMPS's forces are -grad of the documented
    energy on both sides of both switches. Against eq. 15: no force in the free range (the seed's
    soft k_nt1 pull left out) and below k_nt1*l0 at its ends; beyond the switch the seed's force
    minus k_nt2*n*w + k_nt1*l0: the lock engages n*w = 60 nm beyond l0."""
    chains = [bent_chain(k, D0 + ga, D0 + gb) for k, (ga, gb) in enumerate(TETHER_GAPS)]
    frame = run_fixed(tmp_path, chains, links="lepton")[0]

    pulls = {}
    for k, (ga, gb) in enumerate(TETHER_GAPS):
        x = np.array(chains[k])
        got = np.array([vec(frame, 3 * k + i + 1, "f") for i in range(3)])
        assert_bead_forces_close(got, numerical_forces(chain_energy, x, H_LINK), rtol=1e-7,
                                 atol=1e-12)
        # an end bead feels its link only (170 deg: the lock is 30 deg away, exactly 0)
        pulls[ga] = got[0] @ unit(x[0] - x[1])
        pulls[gb] = got[2] @ unit(x[2] - x[1])
    for gap, pull in pulls.items():
        assert pull == pytest.approx(tether_pull(gap), rel=1e-8, abs=1e-12), gap
    seed = {gap: float(link_force(gap, LINK)) for gap in pulls}
    assert pulls[0.5 * L0] == 0.0 > seed[0.5 * L0]                   # free; the seed pulls 5e-6 N
    assert abs(pulls[L0]) < abs(seed[L0]) == pytest.approx(MODEL["k_nt1"] * L0)
    assert abs(pulls[0.0]) < MODEL["k_nt1"] * L0 and seed[0.0] == 0.0
    shift = MODEL["k_nt2"] * N_OFF * W_LINK + MODEL["k_nt1"] * L0    # 0.06 N
    far = LOCK + 20 * W_LINK
    assert pulls[far] == pytest.approx(seed[far] + shift, rel=1e-8)
    # the documented pulls: 0.35*k*w (3.5e-3 N) at the switch's centre, 6.1e-8 N at gap l0
    assert -pulls[LOCK] == pytest.approx(0.5 * math.log(2) * MODEL["k_nt2"] * W_LINK, rel=1e-8)
    assert -pulls[L0] == pytest.approx(6.1e-8, rel=0.01)
    assert pulls[TOUCH] == pytest.approx(0.5 * math.log(2) * MODEL["k_c"] * W_LINK, rel=1e-8)


# angles (deg) on both sides of the lock's switch (centre theta0 - n*w_t) and links (m)
SWITCH_DEG = MODEL["theta0"] - math.degrees(N_OFF * W_FLEX)
LOCK_ROWS = [(175.0, R_REF, R_REF), (150.0, R_REF, R_REF), (MODEL["theta0"], R_REF, R_REF)]
LOCK_ROWS += [(SWITCH_DEG + math.degrees(k * W_FLEX), R_REF, R_REF) for k in (3, 1, 0, -1, -3)]
LOCK_ROWS += [(130.0, R_REF, R_REF), (100.0, R_REF, R_REF), (130.0, 2.0e-3, 3.0e-3)]


def test_lepton_flex_lock_is_its_energy_and_the_tables_stop_moved_below_theta0(tmp_path):
    """angle_style lepton with lammps_lepton's flex lock: LAMMPS's forces are -grad of the
    documented energy (tethers included) on both sides of the switch. Against eqs. 16-25: no
    force above theta0 and ~0 at it; well below, the seed's forces times L_ref/L (the table's
    constant stiffness) times (dtheta - n*w_t)/dtheta: the stop engages n*w_t = 0.0024 deg
    below."""
    rng = np.random.default_rng(7)
    chains = []
    for k, (theta, l1, l2) in enumerate(LOCK_ROWS):
        centre = np.array([-0.015 + 0.01 * (k % 4), -0.015 + 0.01 * (k // 4), 0.01])
        r1, r2 = flex_reference.triplet(theta, l1, l2, flex_reference.random_orientation(rng))
        chains.append([centre + r1, centre, centre + r2])
    frame = run_fixed(tmp_path, chains, links="lepton")[0]

    for k, (theta, l1, l2) in enumerate(LOCK_ROWS):
        x = np.array(chains[k])
        got = np.array([vec(frame, 3 * k + i + 1, "f") for i in range(3)])
        assert_bead_forces_close(got, numerical_forces(chain_energy, x, H_FLEX), rtol=1e-7,
                                 atol=1e-12)
        lock = got - numerical_forces(lambda y: chain_energy(y) - flex_lock_energy(*y), x, H_LINK)
        closing = math.radians(MODEL["theta0"] - theta)
        seed = np.array(flex_reference.flex_forces(x[0], x[1], x[2], MODEL["k_theta"],
                                                   MODEL["theta0"]))
        if theta > MODEL["theta0"]:
            assert np.abs(lock).max() < 1e-100 and np.abs(seed).max() == 0.0
        elif theta == MODEL["theta0"]:   # the switch's tail: 2.1e-10 N on an outer bead
            tail = K_FLEX * W_FLEX * softplus(-N_OFF) / (1 + math.exp(N_OFF)) / l1
            assert np.linalg.norm(lock[0]) == pytest.approx(tail, rel=1e-6)
            assert tail == pytest.approx(2.1e-10, rel=0.02) and np.abs(seed).max() < 1e-13
        elif closing > 20 * W_FLEX:
            scale = (R_REF / 2) / (l1 * l2 / (l1 + l2)) * (closing - N_OFF * W_FLEX) / closing
            np.testing.assert_allclose(lock, scale * seed, rtol=1e-7, atol=1e-12)
    # the documented factor at 130 deg between links of 2.5 mm: 0.99976
    assert (10 - math.degrees(N_OFF * W_FLEX)) / 10 == pytest.approx(0.99976, abs=5e-6)


# --- the benchmark deck -----------------------------------------------------------------------

@pytest.mark.parametrize("links", sorted(lammps_case.LINK_DECKS))
def test_bench_deck_on_one_and_two_ranks(tmp_path, links):
    """inputs/bench/in.bench_lammps on a small packing, with either links: both runs finish, the
    timing of the second is parsed, and 1 and 2 ranks (processors 2 1 1) agree."""
    chains = build_chains(n_chains=10, chain_length=24, container=Box(0.02, 0.02, 0.08), seed=3)
    kinetic = {}
    for nprocs in (1, 2):
        result = lammps_case.run_lammps_case(chains, tmp_path / f"np{nprocs}", nprocs,
                                             steps=300, warmup=100, timeout=120, links=links)
        timing = result["timing"]
        assert (timing["steps"], timing["atoms"], timing["nprocs"]) == (300, 240, nprocs)
        assert timing["loop_time"] > 0 and set(timing["breakdown"]) == {
            "pair", "bond", "neigh", "comm", "output", "modify", "other"}
        last = thermo_tables(open(result["log"]).read())[-1]
        assert list(last["Step"]) == [100, 400]
        kinetic[nprocs] = last["KinEng"].iloc[-1]
    assert kinetic[1] > 0
    assert kinetic[2] == pytest.approx(kinetic[1], rel=1e-9)


def test_ghost_cutoff_covers_a_stretched_link_across_ranks(tmp_path):
    """A chain of 3.4 mm links across the boundary x = 0 of 2 ranks: the link from a bead just
    left of it reaches 3.35 mm into the other rank. The case's cutoff (the table's end, 3.5 mm)
    runs it; LAMMPS's own contact cutoff 2R + skin = 2.5 mm loses the partner."""
    positions = [[[-3.45e-3, 0.0, 0.01], [-0.05e-3, 0.0, 0.01], [3.35e-3, 0.0, 0.01]]]
    write_data_file(chain_set(positions), tmp_path / "chain.data")
    variables = lammps_case.case_variables(tmp_path / "chain.data", tmp_path, steps=0, warmup=0,
                                           half_width=0.02, grid=(2, 1))
    assert variables["comm_cutoff"] == pytest.approx(D0 + L0 + D0 / 4)
    lammps_env.run_lammps(lammps_case.DECK, tmp_path, nprocs=2, variables=variables, timeout=120)
    short = dict(variables, comm_cutoff=D0 + MODEL["skin"])
    with pytest.raises(lammps_env.LammpsError, match="Bond atoms .* missing"):
        lammps_env.run_lammps(lammps_case.DECK, tmp_path, nprocs=2, variables=short, timeout=120)
