"""Independent numpy reference of the model's frictional contact (eqs. 9-14) and deck helpers.

The reference follows the equations as documented in docs/contact-models.md, not the C++:
normal  F_n = k_n*delta - 2*beta_n*sqrt(m*k_n)*v_n, clamped at 0 unless limit_force is off;
tangential: an incremental spring k_t with the dashpot 2*beta_t*sqrt(m*k_t), whose spring part
is capped at mu*|F_n| (no dashpot while sliding); rolling: an incremental spring k_t*R_r^2 on the
relative rolling rotation, capped at mu_r*R_r*|F_n|.

Geometry is fixed (the test decks have no time integration), so velocities and spins are the
same at every step and the history grows by one increment per step. Step 0 is LIGGGHTS's setup
(`run` prints it before any increment), where the history is not advanced.
"""
import math
from dataclasses import dataclass

import numpy as np

from flexchain_tools.measure.dump import read_snapshots as read_dump  # {step: frame by id}


def bead_mass(diameter, density):
    return density * math.pi * diameter**3 / 6.0


@dataclass
class Material:
    kn: float = 1e6                  # N/m
    kt: float = 1e6                  # N/m
    beta_n: float = 0.2
    beta_t: float = 0.2
    mu: float = 0.5
    mu_r: float = 0.5
    effective_mass: bool = False     # PFC3D m_i*m_j/(m_i+m_j) instead of the average mass
    effective_lever: bool = False    # PFC3D R_i*R_j/(R_i+R_j) instead of (R_i+R_j)/2
    limit_force: bool = True         # normal force never attractive


@dataclass
class Bead:
    x: tuple
    diameter: float = 0.002
    density: float = 7850.0
    v: tuple = (0.0, 0.0, 0.0)
    omega: tuple = (0.0, 0.0, 0.0)
    frozen: bool = False

    @property
    def radius(self):
        return self.diameter / 2

    @property
    def mass(self):
        return bead_mass(self.diameter, self.density)


def contact_mass(mat, a, b=None):
    """m in eqs. 10-11: the bead's mass on a wall or against a frozen bead, else the average
    mass (seed) or the effective mass (PFC3D)."""
    if b is None or b.frozen:
        return a.mass
    if a.frozen:
        return b.mass
    if mat.effective_mass:
        return a.mass * b.mass / (a.mass + b.mass)
    return 0.5 * (a.mass + b.mass)


def lever(mat, a, b=None):
    """R_r in eqs. 13-14."""
    if b is None:
        return a.radius
    if mat.effective_lever:
        return a.radius * b.radius / (a.radius + b.radius)
    return 0.5 * (a.radius + b.radius)


def normal_force(mat, m, overlap, vn):
    """Eq. 10 with the sign convention vn < 0 on approach; the clamp unless limit_force off."""
    fn = mat.kn * overlap - 2.0 * mat.beta_n * math.sqrt(m * mat.kn) * vn
    return max(fn, 0.0) if mat.limit_force else fn


def contact_series(mat, a, b=None, nsteps=0, dt=1e-7):
    """Force and torque on bead `a` at steps 0..nsteps, against bead `b` or the wall z = 0
    (normal +z). Returns (force_a, torque_a, torque_b), arrays [nsteps+1, 3]; the force on `b`
    is -force_a."""
    xa = np.asarray(a.x, float)
    va, wa = np.asarray(a.v, float), np.asarray(a.omega, float)
    if b is None:
        n = np.array([0.0, 0.0, 1.0])
        overlap = a.radius - xa[2]
        vb, wb = np.zeros(3), np.zeros(3)
    else:
        d = xa - np.asarray(b.x, float)
        dist = np.linalg.norm(d)
        n = d / dist
        overlap = a.radius + b.radius - dist
        vb, wb = np.asarray(b.v, float), np.asarray(b.omega, float)
    cra = a.radius - 0.5 * overlap
    crb = 0.0 if b is None else b.radius - 0.5 * overlap
    m = contact_mass(mat, a, b)
    rr = lever(mat, a, b)

    vr = va - vb
    vn = vr @ n
    # relative velocity of the two material points at the contact, tangential part
    vtr = (vr - vn * n) - np.cross(cra * wa + crb * wb, n)
    wroll = (wa - wb) - ((wa - wb) @ n) * n

    fn = normal_force(mat, m, overlap, vn)
    gamma_t = 2.0 * mat.beta_t * math.sqrt(m * mat.kt)
    kr = mat.kt * rr**2
    shear = np.zeros(3)
    moment = np.zeros(3)
    forces, torques, partner_torques = [], [], []
    for step in range(nsteps + 1):
        if step > 0:
            shear = shear + vtr * dt
            moment = moment + kr * wroll * dt
        ft = -mat.kt * shear
        cap = mat.mu * abs(fn)
        if np.linalg.norm(ft) > cap:
            ft = ft * cap / np.linalg.norm(ft)
            shear = -ft / mat.kt
        else:
            ft = ft - gamma_t * vtr
        mcap = mat.mu_r * rr * abs(fn)
        if np.linalg.norm(moment) > mcap:
            moment = moment * mcap / np.linalg.norm(moment)
        forces.append(fn * n + ft)
        torques.append(np.cross(-cra * n, ft) - moment)
        partner_torques.append(np.cross(crb * n, -ft) + moment)
    return np.array(forces), np.array(torques), np.array(partner_torques)


# --- decks ------------------------------------------------------------------------------------

MATERIAL_FIXES = """\
fix m1 all property/global kn peratomtypepair 1 {kn!r}
fix m2 all property/global kt peratomtypepair 1 {kt!r}
fix m3 all property/global dampingRatioNormal peratomtypepair 1 {beta_n!r}
fix m4 all property/global dampingRatioTangential peratomtypepair 1 {beta_t!r}
fix m5 all property/global coefficientFriction peratomtypepair 1 {mu!r}
fix m6 all property/global coefficientRollingFriction peratomtypepair 1 {mu_r!r}
"""

HEADER = """\
units si
atom_style granular
atom_modify map array
boundary f f f
newton off
communicate single vel yes
region box block -0.01 0.01 -0.01 0.01 -0.01 0.01 units box
create_box 1 box
neighbor 0.0005 bin
neigh_modify delay 0
"""


def on_off(flag):
    return "on" if flag else "off"


def model_settings(mat):
    """The model keywords of pair_style gran / fix wall/gran for a Material (defaults omitted)."""
    words = []
    if mat.effective_mass:
        words.append("effectiveMass on")
    if not mat.limit_force:
        words.append("limitForce off")
    if mat.effective_lever:
        words.append("effectiveLever on")
    return " ".join(words)


def material_fixes(mat):
    return MATERIAL_FIXES.format(**mat.__dict__)


def bead_lines(beads):
    lines = []
    for k, bead in enumerate(beads, start=1):
        x = " ".join(repr(float(c)) for c in bead.x)
        lines.append(f"create_atoms 1 single {x} units box")
        lines.append(f"set atom {k} diameter {bead.diameter!r} density {bead.density!r}")
        for name, value in zip(("vx", "vy", "vz"), bead.v):
            lines.append(f"set atom {k} {name} {float(value)!r}")
        for name, value in zip(("omegax", "omegay", "omegaz"), bead.omega):
            lines.append(f"set atom {k} {name} {float(value)!r}")
    return "\n".join(lines) + "\n"


DUMP = """\
dump d all custom {every} dump.forces id fx fy fz tqx tqy tqz
dump_modify d sort id format "%d %.17g %.17g %.17g %.17g %.17g %.17g"
"""


def fixed_geometry_deck(mat, beads, wall=False, nsteps=0, dt=1e-7, rolling="linear",
                        pair_model="hooke/ratio", extra=""):
    """Beads at fixed positions (no time integration) with a dump of forces/torques each step."""
    model = f"model {pair_model} tangential history"
    if rolling != "off":
        model += f" rolling_friction {rolling}"
    settings = model_settings(mat)
    text = HEADER + material_fixes(mat)
    text += f"pair_style gran {model} {settings}\npair_coeff * *\n"
    if wall:
        # fix wall/gran reads the model settings after the wall arguments
        text += f"fix wall all wall/gran {model} primitive type 1 zplane 0.0 {settings}\n"
    text += bead_lines(beads)
    text += extra
    text += f"timestep {dt!r}\n" + DUMP.format(every=1) + f"run {nsteps}\n"
    return text


def series(frames, atom_id):
    """(force[n, 3], torque[n, 3]) of one atom over the dumped steps, in step order."""
    steps = sorted(frames)
    table = np.array([frames[s].loc[atom_id, ["fx", "fy", "fz", "tqx", "tqy", "tqz"]]
                      for s in steps], dtype=float)
    return table[:, :3], table[:, 3:]
