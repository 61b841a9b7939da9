"""Contact model hooke/ratio + tangential history + rolling_friction linear (seed eqs. 9-14).

Every deck holds its beads at fixed positions (no time integration), so the relative
velocities and spins are constant and the reference in contact_reference.py can integrate the
history step by step on its own. Forces and torques come from `dump custom` at every step.
"""
import math
import re

import numpy as np
import pytest

from contact_reference import (HEADER, Bead, Material, bead_lines, contact_series,
                               fixed_geometry_deck, material_fixes, model_settings, read_dump,
                               series)
from flexchain_tools.running.liggghts import LiggghtsError

D = 0.002
R = D / 2
DT = 1e-7
# the seed's numbers: k_n = k_s = 1e6 N/m, beta = 0.2, mu = mu_r = 0.5
SEED = Material()


def run_forces(run_deck, deck, subdir):
    run = run_deck(deck, subdir=subdir)
    return read_dump(run.workdir / "dump.forces"), run.output


def assert_matches(actual, expected, scale):
    np.testing.assert_allclose(actual, expected, rtol=1e-9, atol=1e-11 * scale)


def stacked(delta, a_kwargs=None, b_kwargs=None):
    """Bead b at the origin, bead a above it with overlap delta."""
    b = Bead(x=(0.0, 0.0, 0.0), **(b_kwargs or {}))
    a = Bead(x=(0.0, 0.0, D - delta), **(a_kwargs or {}))
    return a, b


# --- normal (eqs. 9-10) -----------------------------------------------------------------------

@pytest.mark.parametrize("effective_mass", [False, True], ids=["average_mass", "effectiveMass_on"])
@pytest.mark.parametrize("va,vb", [(0.0, 0.0), (-0.05, 0.02)], ids=["static", "approaching"])
def test_normal_force_elastic_and_damping(run_deck, effective_mass, va, vb):
    mat = Material(effective_mass=effective_mass)
    # unequal masses, so that the average and the effective mass differ by a factor of ~2.3
    a, b = stacked(1e-6, dict(v=(0, 0, va), density=7850.0), dict(v=(0, 0, vb), density=2500.0))
    frames, _ = run_forces(run_deck, fixed_geometry_deck(mat, [a, b]), "normal")
    fa, _, _ = contact_series(mat, a, b)
    assert_matches(series(frames, 1)[0], fa, 1.0)
    assert_matches(series(frames, 2)[0], -fa, 1.0)
    if va == 0.0:
        assert fa[0, 2] == pytest.approx(SEED.kn * 1e-6)          # 1 N at 1 um
    else:
        other = contact_series(Material(effective_mass=not effective_mass), a, b)[0]
        assert abs(other[0, 2] - fa[0, 2]) > 0.01 * abs(fa[0, 2] - 1.0)


@pytest.mark.parametrize("limit_force", [True, False], ids=["default_clamp", "limitForce_off"])
@pytest.mark.parametrize("speed_factor", [0.9, 1.1], ids=["below_switch", "above_switch"])
def test_normal_force_never_attractive_by_default(run_deck, limit_force, speed_factor):
    mat = Material(limit_force=limit_force)
    delta = 1e-6
    m = 0.5 * 2 * Bead(x=(0, 0, 0)).mass
    # separation speed at which k_n*delta = 2*beta_n*sqrt(m*k_n)*v_n: the total force is 0
    v_switch = mat.kn * delta / (2 * mat.beta_n * math.sqrt(m * mat.kn))
    a, b = stacked(delta, dict(v=(0, 0, speed_factor * v_switch)))
    frames, _ = run_forces(run_deck, fixed_geometry_deck(mat, [a, b]), "clamp")
    fz = series(frames, 1)[0][0, 2]
    raw = mat.kn * delta - 2 * mat.beta_n * math.sqrt(m * mat.kn) * speed_factor * v_switch
    expected = raw if (speed_factor < 1 or not limit_force) else 0.0
    assert fz == pytest.approx(expected, rel=1e-9, abs=1e-12)
    if speed_factor > 1 and not limit_force:
        assert fz < -0.05                                           # attractive, as asked


def test_frozen_partner_acts_like_a_wall_for_the_mass(run_deck):
    mat = Material()
    a, b = stacked(1e-6, dict(v=(0, 0, -0.05), density=7850.0), dict(density=2500.0, frozen=True))
    deck = fixed_geometry_deck(mat, [a, b], extra="group held id 2\nfix hold held freeze\n")
    frames, _ = run_forces(run_deck, deck, "frozen")
    fa, _, _ = contact_series(mat, a, b)
    assert_matches(series(frames, 1)[0], fa, 1.0)
    # m = m_a, not the average
    expected = 1.0 + 2 * 0.2 * math.sqrt(a.mass * 1e6) * 0.05
    assert fa[0, 2] == pytest.approx(expected, rel=1e-12)


# --- tangential (eqs. 11-12) ------------------------------------------------------------------

def test_tangential_dashpot_at_run0_uses_average_mass(run_deck):
    """At setup there is no spring yet: F_t = -2*beta_t*sqrt(m*k_t)*v_t exactly."""
    mat = Material(beta_t=0.3)
    a, b = stacked(1e-6, dict(v=(0.01, 0.0, 0.0), density=7850.0), dict(density=2500.0))
    frames, _ = run_forces(run_deck, fixed_geometry_deck(mat, [a, b]), "dashpot")
    fa, ta, tb = contact_series(mat, a, b)
    m = 0.5 * (a.mass + b.mass)
    assert fa[0, 0] == pytest.approx(-2 * 0.3 * math.sqrt(m * 1e6) * 0.01, rel=1e-12)
    force, torque = series(frames, 1)
    assert_matches(force, fa, 1.0)
    assert_matches(torque, ta, 1e-3)
    assert_matches(series(frames, 2)[1], tb, 1e-3)


def test_tangential_spring_then_coulomb_sliding(run_deck):
    mat = Material()
    a, b = stacked(1e-6, dict(v=(0.01, 0.004, 0.0)))
    nsteps = 700
    frames, _ = run_forces(run_deck, fixed_geometry_deck(mat, [a, b], nsteps=nsteps), "slide")
    fa, ta, tb = contact_series(mat, a, b, nsteps, DT)
    ft = np.linalg.norm(fa[:, :2], axis=1)
    fn = fa[0, 2]
    sliding = np.isclose(ft, mat.mu * fn, rtol=1e-12)
    # the run covers both branches: the spring (+dashpot) first, then sliding at mu*F_n
    assert 100 < np.argmax(sliding) < nsteps - 100 and sliding[-100:].all()
    force, torque = series(frames, 1)
    assert len(force) == nsteps + 1
    assert_matches(force, fa, 1.0)
    assert_matches(torque, ta, 1e-3)
    assert_matches(series(frames, 2)[0], -fa, 1.0)
    assert_matches(series(frames, 2)[1], tb, 1e-3)


# --- rolling (eqs. 13-14) ---------------------------------------------------------------------

@pytest.mark.parametrize("effective_lever", [False, True], ids=["average_lever", "effectiveLever_on"])
def test_rolling_spring_then_cap(run_deck, effective_lever):
    mat = Material(effective_lever=effective_lever)
    w = 10.0
    # pure rolling: the contact points move together, so there is no tangential force
    a, b = stacked(1e-6, dict(omega=(0.0, w, 0.0)), dict(omega=(0.0, -w, 0.0)))
    nsteps = 800
    frames, _ = run_forces(run_deck, fixed_geometry_deck(mat, [a, b], nsteps=nsteps), "roll")
    fa, ta, tb = contact_series(mat, a, b, nsteps, DT)
    rr = R / 2 if effective_lever else R
    cap = mat.mu_r * rr * fa[0, 2]
    mag = np.linalg.norm(ta, axis=1)
    capped = np.isclose(mag, cap, rtol=1e-12)
    assert 50 < np.argmax(capped) < nsteps - 100 and capped[-100:].all()
    # below the cap: k_r = k_t*R_r^2 times the relative rotation 2*w*t
    k = 100
    assert mag[k] == pytest.approx(mat.kt * rr**2 * 2 * w * k * DT, rel=1e-12)
    assert ta[-1, 1] < 0 < tb[-1, 1]                  # opposes the relative rotation of a
    force, torque = series(frames, 1)
    assert_matches(force, fa, 1.0)
    assert_matches(torque, ta, 1e-3)
    assert_matches(series(frames, 2)[1], tb, 1e-3)


def test_oblique_pair_with_sliding_and_rolling(run_deck):
    """All terms at once, on a contact normal along no axis."""
    mat = Material(mu=0.3, mu_r=0.2)
    n = np.array([0.3, -0.5, 0.81])
    n /= np.linalg.norm(n)
    b = Bead(x=(0.0, 0.0, 0.0), v=(0.001, -0.002, 0.0), omega=(2.0, -1.0, 3.0))
    a = Bead(x=tuple(n * (0.00205 - 2e-6)), diameter=0.0021, density=7000.0,
             v=(-0.004, 0.003, 0.002), omega=(-5.0, 4.0, 1.5))
    nsteps = 600
    frames, _ = run_forces(run_deck, fixed_geometry_deck(mat, [a, b], nsteps=nsteps), "oblique")
    fa, ta, tb = contact_series(mat, a, b, nsteps, DT)
    assert_matches(series(frames, 1)[0], fa, 2.0)
    assert_matches(series(frames, 1)[1], ta, 1e-3)
    assert_matches(series(frames, 2)[0], -fa, 2.0)
    assert_matches(series(frames, 2)[1], tb, 1e-3)


# --- wall -------------------------------------------------------------------------------------

@pytest.mark.parametrize("pfc_settings", [False, True], ids=["defaults", "effectiveMass_effectiveLever_on"])
def test_wall_uses_bead_mass_and_radius(run_deck, pfc_settings):
    mat = Material(effective_mass=pfc_settings, effective_lever=pfc_settings)
    a = Bead(x=(0.0, 0.0, R - 1e-6), v=(0.03, -0.01, -0.01), omega=(5.0, 12.0, 2.0))
    nsteps = 600
    frames, _ = run_forces(run_deck, fixed_geometry_deck(mat, [a], wall=True, nsteps=nsteps), "wall")
    fa, ta, _ = contact_series(mat, a, None, nsteps, DT)
    force, torque = series(frames, 1)
    assert_matches(force, fa, 1.0)
    assert_matches(torque, ta, 1e-3)
    # the run reaches both caps (sliding, then rolling with the lever R_i)
    assert np.linalg.norm(fa[-1, :2]) == pytest.approx(mat.mu * fa[-1, 2], rel=1e-12)
    tangential_torque = np.cross(-(R - 0.5e-6) * np.array([0, 0, 1.0]), fa[-1])
    rolling = np.linalg.norm(ta[-1] - tangential_torque)
    assert rolling == pytest.approx(mat.mu_r * R * fa[-1, 2], rel=1e-12)


# --- optimised templates ----------------------------------------------------------------------

@pytest.mark.parametrize("rolling", ["linear", "off"])
def test_no_unoptimized_warning(run_deck, rolling):
    a = Bead(x=(0.0, 0.0, R - 1e-6))
    run = run_deck(fixed_geometry_deck(SEED, [a], wall=True, rolling=rolling), subdir=rolling)
    assert "unoptimized" not in run.output


def test_unoptimized_warning_control(run_deck):
    """The check above can fail: a combination outside the whitelists prints the warning."""
    deck = HEADER + material_fixes(SEED) + bead_lines([Bead(x=(0.0, 0.0, 0.0))]) + \
        "pair_style gran model hooke/ratio tangential no_history\npair_coeff * *\nrun 0\n"
    assert "unoptimized" in run_deck(deck).output


# --- bad input --------------------------------------------------------------------------------

# case: (fix ID, replacement value or None to leave the fix out, expected error)
BAD_INPUT = {
    "missing_rolling_friction": ("m6", None, r"Could not locate .* for coefficientRollingFriction "
                                 r"as requested by rolling_friction linear"),
    "missing_damping_ratio": ("m3", None, r"Could not locate .* for dampingRatioNormal "
                              r"as requested by model hooke/ratio"),
    "negative_kn": ("m1", "-1e6", r"kn has -1e\+06 for atom types 1 1; the valid range is kn > 0 \(N/m\)"),
    "zero_kn": ("m1", "0", r"kn has 0 .*kn > 0"),
    "negative_kt": ("m2", "-5", r"kt has -5 .*kt >= 0 \(N/m\)"),
    "negative_damping_ratio": ("m3", "-0.2", r"dampingRatioNormal has -0.2 .*\[0, 1\]"),
    "damping_ratio_above_one": ("m4", "1.5", r"dampingRatioTangential has 1.5 .*\[0, 1\]"),
    "negative_rolling_friction": ("m6", "-0.1", r"coefficientRollingFriction has -0.1 .*>= 0"),
}


@pytest.mark.parametrize("case", sorted(BAD_INPUT))
@pytest.mark.parametrize("wall", [False, True], ids=["pair", "wall"])
def test_bad_input_is_a_clear_error(run_deck, case, wall):
    fix_id, value, pattern = BAD_INPUT[case]
    lines = []
    for line in material_fixes(SEED).splitlines():
        words = line.split()
        if words[1] != fix_id:
            lines.append(line)
        elif value is not None:
            lines.append(" ".join(words[:-1] + [value]))
    model = "model hooke/ratio tangential history rolling_friction linear"
    deck = HEADER + "\n".join(lines) + "\n" + bead_lines([Bead(x=(0.0, 0.0, R - 1e-6))])
    if wall:
        deck += f"fix wall all wall/gran {model} primitive type 1 zplane 0.0\n"
    else:
        deck += f"pair_style gran {model}\npair_coeff * *\n"
    deck += "run 0\n"
    with pytest.raises(LiggghtsError) as error:
        run_deck(deck)
    assert re.search(pattern, error.value.message), error.value.message


def test_bad_setting_value_is_a_clear_error(run_deck):
    deck = HEADER + material_fixes(SEED) + \
        "pair_style gran model hooke/ratio tangential history effectiveMass maybe\n"
    with pytest.raises(LiggghtsError) as error:
        run_deck(deck)
    assert "effectiveMass" in error.value.message and "maybe" in error.value.message


# --- restart ----------------------------------------------------------------------------------

RESTART_SETUP = """\
group held id 1 2
group free id 3 4
fix gravi free gravity 9.81 vector 0.0 0.0 -1.0
fix integr free nve/sphere
"""
RESTART_DUMP = """\
dump d all custom {every} dump.forces id x y z vx vy vz fx fy fz tqx tqy tqz
dump_modify d sort id format "%d %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g"
"""


def restart_beads():
    """A held pair above the wall, loaded in sliding and rolling (below both caps by the end),
    and a free bead resting on the wall under a free bead, both sliding and spinning."""
    lift = np.array([0.0, 0.0, 0.004])
    a, b = stacked(1e-6, dict(v=(0.006, 0.0, 0.0), omega=(0.0, 3.0, 0.0)),
                   dict(omega=(0.0, -3.0, 0.0)))
    a.x, b.x = tuple(np.add(a.x, lift)), tuple(np.add(b.x, lift))
    # overlaps near the static ones (m*g/k_n ~ 3e-10 m), so the free beads stay in contact
    on_wall = Bead(x=(0.005, 0.0, R - 6e-10), v=(0.002, 0.0, 0.0), omega=(0.0, 5.0, 0.0))
    on_top = Bead(x=(0.0051, 0.0, R - 6e-10 + math.sqrt((D - 3e-10)**2 - 1e-8)),
                  omega=(1.0, 0.0, 0.0))
    return [a, b, on_wall, on_top]


def test_restart_preserves_contact_and_rolling_history(run_deck):
    mat = Material(effective_mass=True, limit_force=False)
    half = 300
    model = "model hooke/ratio tangential history rolling_friction linear"
    settings = model_settings(mat)
    wall = f"fix wall all wall/gran {model} primitive type 1 zplane 0.0 {settings}\n"
    start = HEADER + material_fixes(mat) + f"pair_style gran {model} {settings}\npair_coeff * *\n" \
        + wall + bead_lines(restart_beads()) + RESTART_SETUP + f"timestep {DT!r}\n"

    whole = run_deck(start + RESTART_DUMP.format(every=2 * half) + f"run {2 * half}\n",
                     subdir="whole")
    first = run_deck(start + f"run {half}\nwrite_restart contacts.restart\n", subdir="split")
    # not in a LIGGGHTS 3.8 restart file: newton, neighbour and comm settings, the time step,
    # and the contact model settings (only the model names are stored): the pair style is
    # given again, and its contact history comes back from the restart file
    second = run_deck("read_restart contacts.restart\nnewton off\nneigh_modify delay 0\n"
                      f"communicate single vel yes\ntimestep {DT!r}\n" + material_fixes(mat)
                      + f"pair_style gran {model} {settings}\npair_coeff * *\n" + wall
                      + "fix gravi free gravity 9.81 vector 0.0 0.0 -1.0\nfix integr free nve/sphere\n"
                      + RESTART_DUMP.format(every=half)
                      + f"run {half}\n", subdir="split")
    assert "unoptimized" not in first.output + second.output
    expected = read_dump(whole.workdir / "dump.forces")[2 * half]
    actual = read_dump(second.workdir / "dump.forces")[2 * half]
    # held beads: constant velocities, so the split run must reproduce the history exactly
    np.testing.assert_allclose(actual.loc[[1, 2]], expected.loc[[1, 2]], rtol=1e-12, atol=1e-20)
    # free beads: LIGGGHTS's setup after read_restart evaluates the dashpots with the full-step
    # velocity where the uninterrupted run used the half-step one (stock velocity Verlet), so
    # the first kick differs slightly; measured: positions to ~5e-15 m, velocities to ~2e-6 of
    # their largest component, forces to ~1e-6 of a bead's weight
    free = [3, 4]
    weight = restart_beads()[2].mass * 9.81
    tolerance = {"x": 1e-13, "y": 1e-13, "z": 1e-13,
                 "fx": 1e-5 * weight, "fy": 1e-5 * weight, "fz": 1e-5 * weight,
                 "tqx": 1e-5 * weight * R, "tqy": 1e-5 * weight * R, "tqz": 1e-5 * weight * R}
    for column in ["vx", "vy", "vz"]:
        tolerance[column] = 1e-5 * np.abs(expected.loc[free, column]).max()
    for column, atol in tolerance.items():
        np.testing.assert_allclose(actual.loc[free, column], expected.loc[free, column],
                                   rtol=0, atol=atol, err_msg=column)
    # the held pair carries its history through the restart: it matches the reference at 2N
    a, b = restart_beads()[:2]
    fa, ta, tb = contact_series(mat, a, b, 2 * half, DT)
    assert 0.3 < np.linalg.norm(fa[-1, :2]) / (mat.mu * fa[-1, 2]) < 0.95
    rolling = (tb[-1] - ta[-1]) / 2                      # equal radii: T_a = -c n x F_t - M_r
    assert 0.3 < np.linalg.norm(rolling) / (mat.mu_r * R * fa[-1, 2]) < 0.95
    assert_matches(actual.loc[1, ["fx", "fy", "fz"]].to_numpy(float), fa[-1], 1.0)
    assert_matches(actual.loc[1, ["tqx", "tqy", "tqz"]].to_numpy(float), ta[-1], 1e-3)
    assert_matches(actual.loc[2, ["tqx", "tqy", "tqz"]].to_numpy(float), tb[-1], 1e-3)


def test_rolling_history_follows_a_rotating_contact(run_deck):
    """Load a rolling moment, then turn the pair rigidly by 90 degrees about z (no relative
    spin). The stored moment is projected onto the new tangent plane and rescaled each step:
    its magnitude is kept exactly, it stays perpendicular to the normal, and it turns with the
    contact up to an error of order (steps * angle_per_step^2), the projection's second order
    term when the moment has components both in and out of the plane of rotation."""
    mat = Material()
    w = (0.0, 10.0, 5.0)
    a = Bead(x=(D - 1e-6, 0.0, 0.0), omega=w)
    b = Bead(x=(0.0, 0.0, 0.0), omega=tuple(-c for c in w))
    load, turn = 100, 1000
    period = 4 * turn * DT
    deck = fixed_geometry_deck(mat, [a, b], nsteps=load)
    deck += f"fix turn all move rotate 0.0 0.0 0.0 0.0 0.0 1.0 {period!r}\nrun {turn}\n"
    frames, _ = run_forces(run_deck, deck, "turn")
    fa, ta, tb = contact_series(mat, a, b, load, DT)
    loaded = (tb[-1] - ta[-1]) / 2                  # the rolling moment: +M_r on b, -M_r on a
    assert np.linalg.norm(loaded) < 0.9 * mat.mu_r * R * fa[-1, 0]
    force, torque = series(frames, 1)
    np.testing.assert_allclose(torque[load], ta[-1], rtol=1e-9, atol=1e-15)

    moment = (series(frames, 2)[1][-1] - torque[-1]) / 2
    normal = np.array([0.0, 1.0, 0.0])
    assert np.linalg.norm(moment) == pytest.approx(np.linalg.norm(loaded), rel=1e-9)
    assert abs(moment @ normal) < 1e-9 * np.linalg.norm(loaded)
    turned = np.array([-loaded[1], loaded[0], loaded[2]])
    bound = turn * (0.5 * math.pi / turn) ** 2 * np.linalg.norm(loaded)
    assert np.linalg.norm(moment - turned) < bound
    # no tangential load: the rotation is rigid, and the normal force is now along y
    np.testing.assert_allclose(torque[-1], -moment, atol=1e-12 * np.linalg.norm(loaded))
    np.testing.assert_allclose(force[-1], fa[-1, 0] * normal, atol=1e-9)


ISSUE_SNIPPET = HEADER.replace("atom_style granular", "atom_style hybrid granular molecular") + """\
pair_style gran model hooke/ratio tangential history rolling_friction linear
pair_coeff * *
fix m1 all property/global kn peratomtypepair 1 1e6
fix m2 all property/global kt peratomtypepair 1 1e6
fix m3 all property/global dampingRatioNormal peratomtypepair 1 0.2
fix m4 all property/global dampingRatioTangential peratomtypepair 1 0.2
fix m5 all property/global coefficientFriction peratomtypepair 1 0.5
fix m6 all property/global coefficientRollingFriction peratomtypepair 1 0.5
fix wall all wall/gran model hooke/ratio tangential history rolling_friction linear primitive type 1 zplane 0.0
"""


def test_issue_snippet_runs_as_written(run_deck):
    """The contact lines of issue 3, verbatim, with the atom style for chains."""
    on_wall = Bead(x=(0.0, 0.0, R - 1e-5), v=(0.003, 0.0, 0.0))
    on_top = Bead(x=(0.0, 0.0, R - 1e-5 + D - 1e-6), v=(0.0, 0.0, -0.01), omega=(0.0, 4.0, 0.0))
    nsteps = 50
    deck = ISSUE_SNIPPET + bead_lines([on_wall, on_top]) + f"timestep {DT!r}\n" \
        + "dump d all custom 1 dump.forces id fx fy fz tqx tqy tqz\n" \
        + 'dump_modify d sort id format "%d %.17g %.17g %.17g %.17g %.17g %.17g"\n' + f"run {nsteps}\n"
    frames, output = run_forces(run_deck, deck, "snippet")
    assert "unoptimized" not in output
    pair_f, pair_t_top, pair_t_wall = contact_series(SEED, on_top, on_wall, nsteps, DT)
    wall_f, wall_t, _ = contact_series(SEED, on_wall, None, nsteps, DT)
    assert_matches(series(frames, 2)[0], pair_f, 10.0)
    assert_matches(series(frames, 2)[1], pair_t_top, 1e-3)
    assert_matches(series(frames, 1)[0], wall_f - pair_f, 10.0)
    assert_matches(series(frames, 1)[1], wall_t + pair_t_wall, 1e-2)


def test_contact_across_two_ranks_matches_reference(run_deck):
    """A contact whose beads sit on different MPI ranks (the box splits at x = 0): each rank
    holds the pair with a ghost partner (newton off) and must give the reference history."""
    mat = Material(mu=0.3, mu_r=0.2)
    n = np.array([0.9, 0.3, -0.2])
    n /= np.linalg.norm(n)
    half = 0.5 * (D - 2e-6) * n
    a = Bead(x=tuple(half), v=(-0.006, 0.06, 0.03), omega=(3.0, -16.0, 12.0))
    b = Bead(x=tuple(-half), v=(0.001, -0.001, 0.0), omega=(-2.0, 1.0, 4.0))
    nsteps = 400
    deck = fixed_geometry_deck(mat, [a, b], nsteps=nsteps).replace(
        "region box", "processors 2 1 1\nregion box")
    run = run_deck(deck, nprocs=2, subdir="np2")
    assert "on 2 procs" in run.output
    frames = read_dump(run.workdir / "dump.forces")
    fa, ta, tb = contact_series(mat, a, b, nsteps, DT)
    # sliding by the end of the run
    assert np.linalg.norm(fa[-1] - (fa[-1] @ n) * n) == pytest.approx(mat.mu * (fa[-1] @ n))
    assert_matches(series(frames, 1)[0], fa, 2.0)
    assert_matches(series(frames, 1)[1], ta, 1e-3)
    assert_matches(series(frames, 2)[0], -fa, 2.0)
    assert_matches(series(frames, 2)[1], tb, 1e-3)
