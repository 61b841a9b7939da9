"""An independent numpy version of the model's flex-angle law (eqs. 16-25), and the data-file, deck and
dump helpers of test_chain_flex.py.

The force law follows the model's construction with cross products (eqs. 19-20), with the direction
reversed as issue 3 requires: the printed (r1 x r2) x r1 points from r1 towards r2, which closes the
angle; the stop must open it. The LIGGGHTS style uses a different but equivalent closed form, so the
two agree only if both are right.
"""
from pathlib import Path

import numpy as np

from flexchain_tools.measure.dump import read_snapshots as read_dump  # {step: frame by id}

DIAMETER = 0.002          # m, the model's d0
DENSITY = 7850.0          # kg/m^3, steel
MASS = DENSITY * np.pi * DIAMETER**3 / 6


def _norm(a):
    return np.linalg.norm(a, axis=-1)


def _dot(a, b):
    return np.einsum("...k,...k->...", a, b)


def flex_angle(x1, x0, x2):
    """theta of eq. 18 (radians), for arrays of triplets (..., 3)."""
    r1, r2 = x1 - x0, x2 - x0
    # arctan2 is eq. 18's arccos(r1.r2/(|r1||r2|)), but accurate near 0 and 180 degrees
    return np.arctan2(_norm(np.cross(r1, r2)), _dot(r1, r2))


def flex_energy(x1, x0, x2, k_theta, theta0_deg):
    """E = 0.5*k_theta*dtheta^2*|r1||r2|/(|r1|+|r2|) where theta < theta0, else 0."""
    r1, r2 = _norm(x1 - x0), _norm(x2 - x0)
    dtheta = np.maximum(np.radians(theta0_deg) - flex_angle(x1, x0, x2), 0.0)
    return 0.5 * k_theta * dtheta**2 * r1 * r2 / (r1 + r2)


def theta_rate(x1, x0, x2, v1, v0, v2):
    """d(theta)/dt by a central difference along the velocities (independent of any formula)."""
    r = np.minimum(_norm(x1 - x0), _norm(x2 - x0))
    speed = np.maximum.reduce([_norm(v1 - v0), _norm(v2 - v0), np.full_like(r, 1e-300)])
    h = (1e-7 * r / speed)[..., None]
    plus = flex_angle(x1 + h * v1, x0 + h * v0, x2 + h * v2)
    minus = flex_angle(x1 - h * v1, x0 - h * v0, x2 - h * v2)
    return (plus - minus) / (2 * h[..., 0])


def flex_forces(x1, x0, x2, k_theta, theta0_deg, damping=0.0, velocities=None, masses=None):
    """Forces (f1, f0, f2) on the triplets (x1, x0, x2) (arrays (..., 3)), x0 the centre.

    damping > 0 needs velocities=(v1, v0, v2) and masses=(m1, m0, m2): the dashpot
    2*damping*sqrt(m_mean*k_theta*L)*dtheta/dt on the scalar force, L = |r1||r2|/(|r1|+|r2|),
    and the total never closes the angle (clamped at 0).
    """
    x1, x0, x2 = (np.asarray(a, dtype=float) for a in (x1, x0, x2))
    r1, r2 = x1 - x0, x2 - x0                                   # eqs. 16-17
    n1, n2 = _norm(r1)[..., None], _norm(r2)[..., None]
    theta = flex_angle(x1, x0, x2)                              # eq. 18
    w1 = np.cross(np.cross(r1, r2), r1)                         # eq. 19 as printed (closes)
    w2 = np.cross(np.cross(r2, r1), r2)                         # eq. 20 as printed (closes)
    # corrected: opens the angle (an exactly straight triplet has no plane and no force)
    v1_hat = -w1 / np.where(_norm(w1) > 0, _norm(w1), 1.0)[..., None]
    v2_hat = -w2 / np.where(_norm(w2) > 0, _norm(w2), 1.0)[..., None]
    theta0 = np.radians(theta0_deg)
    df = np.where(theta < theta0, k_theta * (theta0 - theta), 0.0)   # eqs. 21-22
    if np.any(np.asarray(damping) > 0):
        m_mean = sum(masses) / 3.0
        lever = (n1 * n2 / (n1 + n2))[..., 0]
        rate = theta_rate(x1, x0, x2, *velocities)
        damped = np.maximum(df - 2 * damping * np.sqrt(m_mean * k_theta * lever) * rate, 0.0)
        df = np.where(theta < theta0, damped, 0.0)
    df = df[..., None]
    f1 = df * n2 / (n1 + n2) * v1_hat                           # eq. 23
    f2 = df * n1 / (n1 + n2) * v2_hat                           # eq. 24
    f0 = -(f1 + f2)                                             # eq. 25
    return f1, f0, f2


def rotation(axis, angle):
    """Rotation matrix about a unit axis (Rodrigues)."""
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


def triplet(theta_deg, l1, l2, orientation=np.eye(3)):
    """Branch vectors (r1, r2) of a triplet with angle theta_deg, rotated by `orientation`."""
    t = np.radians(theta_deg)
    r1 = np.array([l1, 0.0, 0.0])
    r2 = l2 * np.array([np.cos(t), np.sin(t), 0.0])
    return orientation @ r1, orientation @ r2


def random_orientation(rng):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.diag(r))


# --- LIGGGHTS files -------------------------------------------------------------------------------

def write_data(path, x, angles, n_angle_types, box, bonds=(), n_bond_types=0, velocities=None,
               diameter=DIAMETER, density=DENSITY):
    """A read_data file for atom_style hybrid granular molecular (one molecule id per atom row).

    x: (N, 3) positions, atom ids 1..N; angles: rows (type, a1, a2, a3); bonds: rows (type, a1, a2);
    box: (lo, hi) for all three axes; velocities: optional (N, 3).
    """
    x = np.asarray(x, dtype=float)
    g = "{:.17g}".format   # exact round trip of doubles
    lines = ["LIGGGHTS data file written by tests/flex_reference.py", "",
             f"{len(x)} atoms", "1 atom types"]
    if n_angle_types:
        lines += [f"{len(angles)} angles", f"{n_angle_types} angle types"]
    if n_bond_types:
        lines += [f"{len(bonds)} bonds", f"{n_bond_types} bond types"]
    lo, hi = box
    lines += ["", f"{g(lo)} {g(hi)} xlo xhi", f"{g(lo)} {g(hi)} ylo yhi", f"{g(lo)} {g(hi)} zlo zhi",
              "", "Atoms", ""]
    lines += [f"{i + 1} 1 {g(p[0])} {g(p[1])} {g(p[2])} {g(diameter)} {g(density)} 1"
              for i, p in enumerate(x)]
    if velocities is not None:
        # hybrid granular molecular: id vx vy vz omegax omegay omegaz
        lines += ["", "Velocities", ""]
        lines += [f"{i + 1} {g(v[0])} {g(v[1])} {g(v[2])} 0 0 0" for i, v in enumerate(velocities)]
    if len(bonds):
        lines += ["", "Bonds", ""]
        lines += [f"{n + 1} {t} {a} {b}" for n, (t, a, b) in enumerate(bonds)]
    if len(angles):
        lines += ["", "Angles", ""]
        lines += [f"{n + 1} {t} {a} {b} {c}" for n, (t, a, b, c) in enumerate(angles)]
    Path(path).write_text("\n".join(lines) + "\n")


DUMP_COLUMNS = "id type x y z vx vy vz fx fy fz mass omegax omegay omegaz"


def deck(data_file, angle_coeffs, *, newton="off off", comm_cutoff=None, vel="yes",
         processors=None, bond_style="", bond_coeffs=(), before_run="", run="run 0", after_run="",
         dump_every=1, peatom=False):
    """An input deck: read `data_file`, set the chain/flex coefficients, dump full-precision forces.

    newton: 'pair bond' flags; bond_style / bond_coeffs: a stock bond style for chains that need
    links; before_run / after_run: commands just before `run` / at the end.
    """
    columns = DUMP_COLUMNS + (" c_peatom" if peatom else "")
    n_float = len(columns.split()) - 2
    fmt = "%d %d" + " %.17g" * n_float
    comm = "communicate single" + (f" cutoff {comm_cutoff}" if comm_cutoff else "") + f" vel {vel}"
    coeffs = "\n".join([f"angle_coeff {c}" for c in angle_coeffs] +
                       [f"bond_coeff {c}" for c in bond_coeffs])
    return f"""\
atom_style     hybrid granular molecular
atom_modify    map array sort 0 0
boundary       f f f
newton         {newton}
{comm}
units          si
{f"processors {processors}" if processors else ""}
angle_style    chain/flex
{f"bond_style {bond_style}" if bond_style else ""}
read_data      {data_file}
{coeffs}
neighbor       0.001 bin
timestep       1e-6
fix            integr all nve/sphere
compute        pe all pe angle
{"compute        peatom all pe/atom angle" if peatom else ""}
thermo_style   custom step c_pe
thermo_modify  norm no
variable       e equal c_pe
dump           d all custom {dump_every} dump.flex {columns}
dump_modify    d sort id format "{fmt}"
{before_run}
{run}
print          "EANGLE ${{e}}"
{after_run}
"""


def vectors(frame, ids, prefix):
    """(len(ids), 3) array of columns prefix+x/y/z ('' for positions, 'f' forces, 'v' velocities)."""
    cols = [f"{prefix}{c}" for c in "xyz"] if prefix else ["x", "y", "z"]
    return frame.loc[list(ids), cols].to_numpy()
