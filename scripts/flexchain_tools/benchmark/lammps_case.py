"""The LAMMPS case of `scripts/flexchain bench`: the flexchain model in stock LAMMPS styles.

The model (docs/model.md; values in inputs/model.settings) maps onto
  contacts   pair_style granular hooke + damping velocity + tangential linear_history +
             rolling sds + limit_damping, the walls fix wall/gran granular with the same models
  link       bond_style table linear (eq. 15's three linear branches, exact), or (links
             "lepton", the bench case lammps-lepton) bond_style lepton, a smoothly switched
             tether (lammps_lepton)
  flex stop  angle_style table linear (a constant stiffness: the model's split is r-dependent),
             or angle_style lepton, a smoothly switched lock of the same stiffness
docs/lammps-mapping.md gives every parameter's mapping and where it is not exact.

The data file is chain_builder's: LAMMPS's `atom_style hybrid sphere angle` reads the Atoms
columns `id type x y z` + sphere's `diameter density` + angle's `molecule`, the columns that
LIGGGHTS reads for `hybrid granular molecular`, and the header keywords are common to both.

Use in a benchmark:
  bench_command(data file, run_dir, nprocs, steps, warmup, half_width) -> command (list) that
      runs inputs/bench/in.bench_lammps in run_dir (tables written there, environment included);
      run_log.last_run_timing reads its output: the deck runs `run warmup`, then the measured
      `run steps`
or run_lammps_case(chain_set, out_dir, nprocs, steps, warmup) for all of it in one call.
"""
import math
from pathlib import Path

import numpy as np

from flexchain_tools.benchmark import lammps_lepton
from flexchain_tools.benchmark.lammps_env import lammps_command, lammps_version, run_lammps
from flexchain_tools.core.atomic import atomic_path
from flexchain_tools.core.errors import UserError
from flexchain_tools.model.chain_builder import Box, ChainSet, bead_volume, write_data_file
from flexchain_tools.model.model_settings import read_model_settings
from flexchain_tools.running.liggghts import REPO_ROOT
from flexchain_tools.running.run_log import last_run_timing

DECK = REPO_ROOT / "inputs" / "bench" / "in.bench_lammps"
MODEL_DECK = REPO_ROOT / "inputs" / "bench" / "lammps_model.in"   # the styles, included by DECK
# How the link and the flex stop are written: the deck that MODEL_DECK includes for each.
LINK_DECKS = {"table": REPO_ROOT / "inputs" / "bench" / "lammps_links_table.in",
              "lepton": REPO_ROOT / "inputs" / "bench" / "lammps_links_lepton.in"}
BOND_TABLE, BOND_KEYWORD = "link.table", "LINK"
ANGLE_TABLE, ANGLE_KEYWORD = "flex.table", "FLEX"

LINK_CELLS_PER_L0 = 20   # bond table spacing l0/20: the force is exact on any grid that has the
                         # kinks as nodes; the spacing only sets the energy's interpolation error
STRETCH_MARGIN = 0.25    # the table spans r = d0 -/+ 0.25 d0 .. d0 + l0 + 0.25 d0: chain/link's
                         # stretch-warning threshold; a link outside stops LAMMPS with an error
ANGLE_STEPS_PER_DEGREE = range(10, 1001)   # the first that puts theta0 on a node is used


def bead_mass(model: dict) -> float:
    return model["density"] * bead_volume(model["d0"])


def link_force(gap, model):
    """Eq. 15 integrated from a relaxed link at gap 0 (> 0 pushes the beads apart), and its
    energy; as bond_style chain/link (docs/chain-link.md)."""
    k_c, k_nt1, k_nt2, l0 = model["k_c"], model["k_nt1"], model["k_nt2"], model["l0"]
    g = np.asarray(gap, dtype=float)
    s = g - l0
    force = np.where(g <= 0, -k_c * g, np.where(g <= l0, -k_nt1 * g, -(k_nt1 * l0 + k_nt2 * s)))
    energy = np.where(g <= 0, 0.5 * k_c * g**2,
                      np.where(g <= l0, 0.5 * k_nt1 * g**2,
                               0.5 * k_nt1 * l0**2 + k_nt1 * l0 * s + 0.5 * k_nt2 * s**2))
    return force, energy


def link_grid(model):
    """The bond table's nodes r_i = lo + i*(hi - lo)/(N - 1), computed as LAMMPS computes its
    internal grid, so that the file's nodes are LAMMPS's (no spline re-sampling) and the kinks
    r = d0 and r = d0 + l0 are nodes (linear interpolation is then exact for the force)."""
    d0, l0 = model["d0"], model["l0"]
    if not (d0 > 0 and l0 >= 0):
        raise UserError(f"the link table needs d0 > 0 and l0 >= 0, got d0 = {d0}, l0 = {l0}")
    cells_l0 = LINK_CELLS_PER_L0 if l0 > 0 else 0
    h = l0 / LINK_CELLS_PER_L0 if l0 > 0 else STRETCH_MARGIN * d0 / LINK_CELLS_PER_L0
    cells_out = math.ceil(STRETCH_MARGIN * d0 / h - 1e-9)
    n = 2 * cells_out + cells_l0 + 1
    lo, hi = d0 - cells_out * h, d0 + l0 + cells_out * h
    delta = (hi - lo) / (n - 1)
    return np.array([lo + i * delta for i in range(n)])


def flex_stiffness(model):
    """The constant moment stiffness K (N m/rad) of the angle table. The model's force on an outer
    bead, k_theta*dtheta*|r_other|/(|r1|+|r2|), is that of a moment k_theta*L*dtheta about the
    centre, L = |r1||r2|/(|r1|+|r2|). LAMMPS's table depends on theta only, so L is that of two
    links of d0 + l0/2, the middle of the free range (and the builder's link): L = (d0 + l0/2)/2.
    At other lengths LAMMPS's forces are the model's times L_ref/L (docs/lammps-mapping.md)."""
    return model["k_theta"] * (model["d0"] + model["l0"] / 2) / 2


def angle_grid(theta0_deg):
    """Nodes i*180/(N-1) degrees with theta0 on a node (the kink of the stop)."""
    if not 0 < theta0_deg <= 180:
        raise UserError(f"theta0 must be in (0, 180] degrees, got {theta0_deg}")
    for per_degree in ANGLE_STEPS_PER_DEGREE:
        if abs(theta0_deg * per_degree - round(theta0_deg * per_degree)) < 1e-9:
            n = 180 * per_degree + 1
            step = 180.0 / (n - 1)
            return np.array([i * step for i in range(n)])
    raise UserError(f"theta0 = {theta0_deg} deg is not a multiple of 1/1000 degree: the LAMMPS "
                    "angle table cannot put its kink on a node")


def write_tables(model: dict, directory) -> dict:
    """Write link.table and flex.table into `directory`; return the deck variables
    {bond_table, bond_n, angle_table, angle_n} (paths absolute)."""
    directory = Path(directory)
    r = link_grid(model)
    force, energy = link_force(r - model["d0"], model)
    bond_path = directory / BOND_TABLE
    rows = "\n".join(f"{i + 1} {x!r} {e!r} {f!r}" for i, (x, e, f)
                     in enumerate(zip(r.tolist(), energy.tolist(), force.tolist())))
    with atomic_path(bond_path) as temporary:
        temporary.write_text(
            "# flexchain link (eq. 15) for bond_style table linear: r (m), E (J), F (N, > 0\n"
            "# pushes apart); nodes = LAMMPS's grid, kinks at r = d0 and d0 + l0 on nodes\n\n"
            f"{BOND_KEYWORD}\nN {len(r)} EQ {model['d0']!r}\n\n{rows}\n")

    theta = angle_grid(model["theta0"])
    k_moment = flex_stiffness(model)
    closing = np.radians(np.maximum(model["theta0"] - theta, 0.0))
    energy = 0.5 * k_moment * closing**2
    # the file's last column is -dE/dtheta per degree (LAMMPS converts it to per radian)
    per_degree = k_moment * closing * math.pi / 180
    angle_path = directory / ANGLE_TABLE
    rows = "\n".join(f"{i + 1} {t!r} {e!r} {f!r}"
                     for i, (t, e, f) in enumerate(zip(theta.tolist(), energy.tolist(),
                                                       per_degree.tolist())))
    with atomic_path(angle_path) as temporary:
        temporary.write_text(
            f"# flexchain flex stop for angle_style table linear: K = {k_moment!r} N m/rad below "
            f"theta0 = {model['theta0']!r} deg\n# theta (deg), E (J), -dE/dtheta (J/deg)\n\n"
            f"{ANGLE_KEYWORD}\nN {len(theta)} EQ {model['theta0']!r}\n\n{rows}\n")
    return {"bond_table": str(bond_path.resolve()), "bond_n": len(r),
            "angle_table": str(angle_path.resolve()), "angle_n": len(theta)}


def lammps_parameters(model: dict, mass: float) -> dict:
    """The deck variables of the contacts, walls, integration and ghost cutoff for beads of one
    size and `mass` (kg). The mapping (docs/lammps-mapping.md):

    normal:     F = k_n*delta - eta_n*v_n, clamped at 0 (limit_damping). Ours: eta =
                2*beta_n*sqrt(m*k_n), m the average mass (beads) or m_i (wall), so m for beads of
                one mass in both cases. `damping velocity` takes eta_n as given (exact);
                `viscoelastic` would scale it with the contact radius sqrt(delta*R_eff), and
                `mass_velocity` with m_eff, which differs between pair (m/2) and wall (m).
    tangential: LAMMPS's dashpot is x_gamma_t*eta_n; ours is 2*beta_t*sqrt(m*k_t).
    rolling:    LAMMPS's moment is R_eff*k_roll*(R_eff*theta) capped at R_eff*mu_roll*F_n, R_eff
                = R/2 between equal beads, R on a flat wall; ours is k_t*R_r^2*theta capped at
                mu_r*R_r*F_n with R_r = R (beads, (R_i+R_j)/2) and R (wall). So k_roll =
                k_t*(R_r/R_eff)^2 and mu_roll = mu_r*R_r/R_eff: 4 k_t, 2 mu_r between beads and
                k_t, mu_r on a wall; no rolling dashpot (gamma_roll = 0), as in the model.
    """
    eta_n = 2 * model["beta_n"] * math.sqrt(mass * model["kn"])
    gamma_t = 2 * model["beta_t"] * math.sqrt(mass * model["kt"])
    if eta_n == 0 and gamma_t > 0:
        raise UserError("LAMMPS's tangential dashpot is a multiple of the normal one: beta_t > 0 "
                        "needs beta_n > 0")
    lever_ratio = 2.0    # R_r/R_eff between equal beads: R/(R/2)
    return {
        "kn": model["kn"], "eta_n": eta_n,
        "kt": model["kt"], "xt": gamma_t / eta_n if eta_n else 0.0, "mu_s": model["mu_s"],
        "k_roll": model["kt"] * lever_ratio**2, "mu_roll": model["mu_r"] * lever_ratio,
        "k_roll_wall": model["kt"], "mu_roll_wall": model["mu_r"],
        "bead_mass": mass,
        "dt": model["dt"], "skin": model["skin"], "gravity": model["gravity"],
        # With newton_bond on a link is computed by the owner of one bead and an angle by the
        # owner of its centre, so the partners (one link away) must be ghosts when the lists are
        # built; they stay ghosts until the next build, so no skin is needed. The longest link
        # allowed is the table's end (beyond it LAMMPS stops), chain/link's stretch warning; the
        # lepton tether has no end and keeps it (a longer link across ranks then stops LAMMPS:
        # "Bond atoms missing"). LAMMPS takes the larger of this and its contact cutoff 2R + skin.
        "comm_cutoff": float(link_grid(model)[-1]),
    }


def link_variables(model: dict, directory, links: str) -> dict:
    """The link deck of `links` (a key of LINK_DECKS) and its variables: the tables (written
    into `directory`), or the Lepton energies (lammps_lepton)."""
    if links not in LINK_DECKS:
        raise UserError(f"the LAMMPS links are one of {', '.join(LINK_DECKS)}, got {links!r}")
    if links == "table":
        variables = write_tables(model, directory)
    else:
        variables = lammps_lepton.lepton_variables(model, flex_stiffness(model))
    return {"links_file": str(LINK_DECKS[links]), **variables}


def model_variables(model: dict, directory, links="table") -> dict:
    """The variables of lammps_model.in (styles and coefficients) with the links `links`, any
    tables written into `directory`."""
    variables = {"model_file": str(MODEL_DECK)}
    variables.update(link_variables(model, directory, links))
    variables.update(lammps_parameters(model, bead_mass(model)))
    return variables


def case_variables(data, run_dir, steps, warmup, half_width, model=None, grid=(1, 1),
                   links="table") -> dict:
    """Write any tables into `run_dir` and return every deck variable of a run on the beads of
    the data file `data` (from chain_builder.write_data_file) between the walls x, y = +-half_width
    (a number, or (half_x, half_y)). grid: (px, py) of `processors px py 1`; links: a key of
    LINK_DECKS."""
    model = read_model_settings() if model is None else model
    data = Path(data)
    if not data.is_file():
        raise UserError(f"the data file {data} does not exist")
    half_x, half_y = (half_width, half_width) if np.isscalar(half_width) else half_width
    variables = {"data": str(data.resolve()), "steps": int(steps), "warmup": int(warmup),
                 "half_x": half_x, "half_y": half_y, "px": grid[0], "py": grid[1]}
    variables.update(model_variables(model, run_dir, links))
    return variables


def bench_command(data, run_dir, nprocs, steps, warmup, half_width, model=None, grid=None,
                  links="table"):
    """The command (a list, environment included) that runs the case in `run_dir`; any tables
    are written there first. Its output (screen or run_dir/log.lammps) is for
    run_log.last_run_timing. grid defaults to (nprocs, 1): `processors nprocs 1 1`, as ours."""
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    variables = case_variables(data, run_dir, steps, warmup, half_width, model,
                               grid or (nprocs, 1), links)
    return lammps_command(DECK, nprocs, variables, log_file="log.lammps")


def run_lammps_case(chain_set: ChainSet, out_dir, nprocs, steps, warmup, model=None, grid=None,
                    timeout=None, links="table") -> dict:
    """Write `chain_set` (built in a Box, whose side walls are used) into `out_dir` and run the
    case there on `nprocs` ranks with the links `links` (a key of LINK_DECKS): `run warmup`,
    then the measured `run steps`.
    Returns {log, timing (run_log.last_run_timing), lammps_version, variables}."""
    model = read_model_settings() if model is None else model
    if not isinstance(chain_set.container, Box):
        raise UserError(f"the LAMMPS case has planar walls; the chains were built in a "
                        f"{chain_set.container.describe()}: use bench_command with half_width")
    if not (math.isclose(chain_set.diameter, model["d0"])
            and math.isclose(chain_set.density, model["density"])):
        raise UserError(f"the chains' beads (d = {chain_set.diameter} m, density "
                        f"{chain_set.density}) differ from the model's (d0 = {model['d0']} m, "
                        f"density {model['density']}): the links and dashpots are the model's")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    data = out_dir / "chains.data"
    write_data_file(chain_set, data)
    half_width = (chain_set.container.lx / 2, chain_set.container.ly / 2)
    variables = case_variables(data, out_dir, steps, warmup, half_width, model,
                               grid or (nprocs, 1), links)
    log = out_dir / "log.lammps"
    run_lammps(DECK, out_dir, nprocs=nprocs, variables=variables, log_file=log.name,
               timeout=timeout)
    return {"log": str(log), "timing": last_run_timing(log.read_text(errors="replace"), "LAMMPS"),
            "lammps_version": lammps_version(), "variables": variables}
