"""The heap workflow: build chains, write the walls, run a heap deck under mpirun, measure.

A run folder holds everything of one case:
  case.json            the case and the deck variables (written before the run)
  chains.data, *.stl   the built chains and the wall meshes
  log.liggghts         LIGGGHTS's log; a resumed run writes log.resume<k>.liggghts
  dump/ vtk/ links/ restart/, final.dump, final.restart   what the deck writes
  profile.csv, heap.png  the angle-of-repose measurement
  chains.pvd, vtp/     the chains for ParaView (paraview.py)
  summary.json         written last and atomically: its presence means the case is complete
"""
import functools
import json
import math
import re
import shutil
import subprocess
import sys
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Optional

import numpy as np

from flexchain_tools import meshes
from flexchain_tools.atomic import write_text_atomic
from flexchain_tools.chain_builder import (BUILD_PACKING, LOOSEST_GROWTH, Cylinder, bead_volume,
                                           build_chains, write_data_file)
from flexchain_tools.errors import UserError
from flexchain_tools.liggghts import REPO_ROOT, liggghts_command
from flexchain_tools.model_settings import read_model_settings
from flexchain_tools.repose_report import analyse_dump
from flexchain_tools.run_log import failure, run_loops

INPUTS = REPO_ROOT / "inputs"
PROTOCOLS = ("lift", "pour")
# The pour forms a cone at every chain length. A lifted column of chains of 12 beads slumps up to
# H/D 4 and topples to one side at H/D 8 (sector spread 18-20 deg), see docs/validation.md.
DEFAULT_PROTOCOL = "pour"


@functools.lru_cache(maxsize=None)
def _model_bead() -> tuple:
    settings = read_model_settings()
    return settings["d0"], settings["density"]


def bead_diameter() -> float:
    """d0 (m) of inputs/model.settings, read when first needed: importing this module (as the
    command line does for its help) needs no checkout."""
    return _model_bead()[0]


def bead_density() -> float:
    """The beads' density (kg/m^3) of inputs/model.settings."""
    return _model_bead()[1]
# The lift deck's settle: the loose fill falls and comes to rest at SETTLE_KN (with the time step
# that it allows), then relaxes at the run's own stiffness for up to MAX_RELAX_TIME.
SETTLE_KN = 1.0e4       # N/m
MAX_RELAX_TIME = 0.1    # s
RESTART_CHECK_TIMEOUT = 120.0   # s for serial LIGGGHTS to read a restart (it takes about 1 s)


# PROVISIONAL: the settled column's aspect ratio H/D by chain length M, (M, H/D) pairs, for
# every preset. They must lie above the column-to-pile transition that `scripts/flexchain
# transition` measures (docs/validation.md); these first values only follow the two facts known
# so far: at M = 12, H/D 1.0 slumps (plateau 0.52) and H/D 8.7 collapses, and at M = 24 H/D 1.0
# stands. Replace them with the measured values.
PROVISIONAL_ASPECT_RATIOS = ((1, 1.0), (4, 1.5), (12, 3.0), (24, 4.0))

# The packing fraction N V_bead / (pi R^2 H) of a column settled in the lift's tube of radius R,
# phi = bulk - wall * d0 / R, by chain length: (M, bulk, wall). Fitted through two settled
# columns per M, in tubes 7.0 and 15.0 bead diameters wide (docs/heaps.md, "Aspect ratio"); the
# tube radius for an aspect ratio follows from it, and every run reports the H/D it reached.
SETTLED_PACKING = ((1, 0.581, 0.166), (12, 0.503, 0.263), (24, 0.505, 0.366))

# The narrowest tube, in bead diameters: a column fewer beads across has the packing of its wall,
# not of the material, and a chain needs about 4 d to turn back inside it (its tightest U-turn is
# half its smallest loop, 5.85 mm between centres, plus a bead).
MIN_TUBE_DIAMETERS = 5.0


def by_chain_length(table, chain_length) -> float:
    """The value of a ((M, value), ...) table at `chain_length`: linear between the listed chain
    lengths, the end values beyond them."""
    lengths, values = zip(*table)
    return float(np.interp(chain_length, lengths, values))


def settled_packing(chain_length: int, radius: float) -> float:
    """The packing fraction of a settled column of chains of `chain_length` in a tube of
    `radius` (m): SETTLED_PACKING, linear in M between its chain lengths."""
    lengths, bulk, wall = zip(*SETTLED_PACKING)
    return float(np.interp(chain_length, lengths, bulk)
                 - np.interp(chain_length, lengths, wall) * bead_diameter() / radius)


def tube_radius(n_beads: int, aspect_ratio: float, packing: float) -> float:
    """The radius R (m) of the tube in which n_beads beads settle at volume fraction `packing`
    into a column of aspect ratio H/D = aspect_ratio: N V_bead / packing = pi R^2 H, H = 2 R H/D."""
    volume = n_beads * bead_volume(bead_diameter())
    return (volume / (2 * math.pi * packing * aspect_ratio)) ** (1 / 3)


@dataclass(frozen=True)
class Preset:
    """The size and numerics of a case. Costs scale with beads x steps (see docs/heaps.md)."""
    name: str
    n_beads: int
    aspect_ratios: tuple      # lift: the settled column's H/D by chain length, ((M, H/D), ...)
    kn: float                 # contact stiffness k_n = k_s, also the link's k_nt2 and k_c (N/m)
    dt: float                 # (s)
    lift_speed: float         # (m/s)
    max_settle_time: float    # (s) settle in the tube; pour: added to max_rest_time
    max_rest_time: float      # (s) heap at rest after the lift; pour: the whole pour
    dump_time: float          # (s) between dumps and periodic restarts

    def aspect_ratio(self, chain_length: int) -> float:
        return by_chain_length(self.aspect_ratios, chain_length)


PRESETS = {
    "quick": Preset("quick", n_beads=720, aspect_ratios=PROVISIONAL_ASPECT_RATIOS,
                    kn=1e5, dt=2.5e-6, lift_speed=0.15,
                    max_settle_time=0.4, max_rest_time=0.6, dump_time=0.05),
    "default": Preset("default", n_beads=4800, aspect_ratios=PROVISIONAL_ASPECT_RATIOS,
                      kn=1e4, dt=8.1e-6, lift_speed=0.05,
                      max_settle_time=0.6, max_rest_time=1.5, dump_time=0.1),
    "paper": Preset("paper", n_beads=40000, aspect_ratios=PROVISIONAL_ASPECT_RATIOS,
                    kn=1e6, dt=8e-7, lift_speed=0.02,
                    max_settle_time=1.0, max_rest_time=3.0, dump_time=0.1),
}


def stable_time_step(kn: float) -> float:
    """dt = 0.2*sqrt(m/(2 k_n)) for the model's bead, to two digits (s)."""
    mass = bead_density() * bead_volume(bead_diameter())
    return float(f"{0.2 * math.sqrt(mass / (2 * kn)):.2g}")


def with_stiffness(preset: Preset, kn: float) -> Preset:
    """The preset at another contact stiffness k_n = k_s (also the links' k_nt2 and k_c), with
    the time step scaled to keep dt = 0.2*sqrt(m/(2 k_n)) for the model's bead."""
    if not (kn > 0 and math.isfinite(kn)):
        raise UserError(f"--kn must be a positive stiffness (N/m), got {kn}")
    return replace(preset, kn=kn, dt=stable_time_step(kn))


@dataclass(frozen=True)
class SoftSettle:
    kn: float   # N/m: contacts, and the links' k_nt2 and k_c
    dt: float   # s


def soft_settle(preset: Preset) -> SoftSettle:
    """The stiffness and time step of the lift deck's settle (phase 1a): SETTLE_KN, or the
    preset's own stiffness if that is softer. The settled column then relaxes for up to
    MAX_RELAX_TIME at the preset's stiffness (1b)."""
    if preset.kn <= SETTLE_KN:
        return SoftSettle(preset.kn, preset.dt)
    return SoftSettle(SETTLE_KN, stable_time_step(SETTLE_KN))


@dataclass(frozen=True)
class HeapCase:
    protocol: str
    chain_length: int
    mu: float
    preset: Preset
    seed: int = 1
    aspect_ratio: Optional[float] = None   # lift: the settled column's H/D; pour: None

    def validate(self):
        if self.protocol not in PROTOCOLS:
            raise UserError(f"--protocol must be one of {', '.join(PROTOCOLS)}, "
                            f"got {self.protocol!r}")
        if not (isinstance(self.chain_length, int) and self.chain_length >= 1):
            raise UserError(f"--chain-length M must be an integer >= 1, got {self.chain_length}")
        if not 0 <= self.mu <= 10:
            raise UserError(f"--mu must lie in [0, 10], got {self.mu}")
        if not (isinstance(self.preset.n_beads, int) and self.preset.n_beads >= 1):
            raise UserError(f"--beads must be an integer >= 1, got {self.preset.n_beads}")
        if self.preset.n_beads < self.chain_length:
            raise UserError(f"the case has {self.preset.n_beads} beads, fewer than one chain of "
                            f"{self.chain_length}")
        if not 0 < self.preset.lift_speed <= 10:
            raise UserError(f"--lift-speed must lie in (0, 10] m/s, got {self.preset.lift_speed}")
        if self.protocol == "pour":
            if self.aspect_ratio is not None:
                raise UserError("--aspect-ratio sets the settled column of the lift protocol; "
                                "the pour has none")
            return
        if not (self.aspect_ratio is not None and 0 < self.aspect_ratio < math.inf):
            raise UserError(f"--aspect-ratio H/D must be a positive number, got "
                            f"{self.aspect_ratio}")
        radius, narrowest = container_radius(self), MIN_TUBE_DIAMETERS * bead_diameter() / 2
        if radius < narrowest:
            largest = (self.n_beads * bead_volume(bead_diameter())
                       / (2 * math.pi * settled_packing(self.chain_length, narrowest)
                          * narrowest**3))
            raise UserError(
                f"--aspect-ratio {self.aspect_ratio:g} with {self.n_beads} beads of M = "
                f"{self.chain_length} needs a tube {2e3 * radius:.2f} mm wide, narrower than "
                f"{MIN_TUBE_DIAMETERS:g} bead diameters ({2e3 * narrowest:g} mm): the packing "
                f"would be the wall's and chains could not turn back in it; for these beads "
                f"H/D must be at most {largest:.3g} (or use more --beads)")

    @property
    def n_chains(self) -> int:
        return self.preset.n_beads // self.chain_length

    @property
    def n_beads(self) -> int:
        return self.n_chains * self.chain_length


def make_case(protocol, chain_length, mu, preset="default", seed=1, beads=None, lift_speed=None,
              kn=None, aspect_ratio=None) -> HeapCase:
    """The case of a preset with the given overrides (None: the preset's); for the lift, the
    aspect ratio defaults to the preset's for this chain length. Validated."""
    p = PRESETS[preset]
    if kn is not None:
        p = with_stiffness(p, kn)
    if beads is not None:
        p = replace(p, n_beads=beads)
    if lift_speed is not None:
        p = replace(p, lift_speed=lift_speed)
    if aspect_ratio is None and protocol == "lift":
        aspect_ratio = p.aspect_ratio(chain_length)
    case = HeapCase(protocol, chain_length, mu, p, seed, aspect_ratio)
    case.validate()
    return case


def case_name(case: HeapCase, replicas: int = 1) -> str:
    """A folder name that tells the case from every other: protocol, M, mu, preset, and each
    value that differs from the preset's (beads, lift speed, stiffness, aspect ratio), the seed
    unless it is 1, and the number of replicas unless it is 1."""
    base = PRESETS[case.preset.name]
    name = f"{case.protocol}-M{case.chain_length}-mu{case.mu:g}-{case.preset.name}"
    if case.preset.n_beads != base.n_beads:
        name += f"-N{case.preset.n_beads}"
    if case.protocol == "lift":
        if case.preset.lift_speed != base.lift_speed:
            name += f"-v{case.preset.lift_speed:g}"
        if case.aspect_ratio != base.aspect_ratio(case.chain_length):
            name += f"-ar{case.aspect_ratio:g}"
    if case.preset.kn != base.kn:
        name += f"-kn{case.preset.kn:g}"
    if case.seed != 1:
        name += f"-seed{case.seed}"
    if replicas != 1:
        name += f"-x{replicas}"
    return name


def container_radius(case: HeapCase) -> float:
    """The lift's tube (lift_tube_radius); the pour's hopper (hopper_radius)."""
    if case.protocol == "pour":
        return hopper_radius(case.n_beads)
    return lift_tube_radius(case.n_beads, case.aspect_ratio, case.chain_length)


def hopper_radius(n_beads: int) -> float:
    """The pour's hopper radius R (m), 20 mm for 4,800 beads and growing as the heap's size,
    N^(1/3): the disk (radius 2 R) then holds the heap at any bead count. On a disk that the
    heap outgrows, the edge holds a steeper heap (docs/validation.md)."""
    return 0.02 * (n_beads / 4800) ** (1 / 3)


def lift_tube_radius(n_beads: int, aspect_ratio: float, chain_length: int) -> float:
    """The tube radius (m) in which n_beads beads of chains of `chain_length` settle into a
    column of `aspect_ratio` H/D. The packing depends a little on the radius (settled_packing):
    a fixed-point iteration, which contracts by about 0.1 per step."""
    radius = tube_radius(n_beads, aspect_ratio, settled_packing(chain_length, math.inf))
    for _ in range(20):
        radius = tube_radius(n_beads, aspect_ratio, settled_packing(chain_length, radius))
    return radius


# --- preparation ------------------------------------------------------------------------------

def prepare(case: HeapCase, run_dir: Path) -> dict:
    """Build the chains, write chains.data and the wall meshes; return the deck's variables."""
    p = case.preset
    d0 = bead_diameter()
    radius = container_radius(case)
    volume = case.n_chains * case.chain_length * bead_volume(d0)
    build_height = volume / (LOOSEST_GROWTH * math.pi * radius**2) + 4 * d0
    try:
        chains = build_chains(case.n_chains, case.chain_length, Cylinder(radius, build_height),
                              diameter=d0, density=bead_density(), packing=BUILD_PACKING,
                              seed=case.seed)
    except UserError as error:
        if case.protocol == "lift":
            raise UserError(f"--aspect-ratio {case.aspect_ratio:g} (a tube of radius "
                            f"{1e3 * radius:.2f} mm): {error}") from None
        raise
    tube_height = chains.fill_height + d0
    # The material settles to a bulk volume fraction of about 0.5. As a cone with a 15-degree
    # flank (flatter than any heap here) it would reach r15; the domain leaves room beyond it.
    bulk = volume / 0.5
    r15 = (3 * bulk / (math.pi * math.tan(math.radians(15)))) ** (1 / 3)
    reach = 1.5 * max(radius, r15) + 5 * d0
    variables = {"inputs": INPUTS, "settings": INPUTS / "model.settings",
                 "data_file": "chains.data", "kn": p.kn, "kt": p.kn, "dt": p.dt, "mu": case.mu,
                 "dump_time": p.dump_time, "restart_time": p.dump_time,
                 "catch_radius": reach - d0}     # beads thrown outward stay in the domain
    if case.protocol == "lift":
        # The tube moves in the lift, where every triangle is moved and tested at every step:
        # rings up to 8 facet widths tall (smallest angle 7.1 deg, above the deck's curvature
        # of 6 deg) make the same facets from a third of the triangles of the default aspect.
        tube = meshes.frustum(radius, radius, 0.0, tube_height, aspect=8.0)
        meshes.write_stl(run_dir / "cylinder.stl", tube, "cylinder")
        # The lift loads, segment by segment, only the rings of the tube that a bead can reach.
        ring_height = float(np.diff(np.unique(tube[..., 2])).max())
        settle = soft_settle(p)
        variables.update(cylinder_mesh="cylinder.stl", cylinder_radius=radius,
                         target_aspect_ratio=case.aspect_ratio,
                         tube_ring=ring_height, lift_speed=p.lift_speed,
                         settle_kn=settle.kn, settle_dt=settle.dt,
                         max_settle_time=p.max_settle_time, max_relax_time=MAX_RELAX_TIME,
                         max_rest_time=p.max_rest_time)
        z_range = (-0.005, 2 * tube_height + 2 * d0)
        max_steps = (p.max_settle_time / settle.dt
                     + (MAX_RELAX_TIME + tube_height / p.lift_speed + p.max_rest_time) / p.dt)
    else:
        # A hopper tube above a 60-degree funnel whose orifice (radius 0.75 R) lets chains
        # flow: an orifice of radius 0.4 R (R = 9 mm) jammed chains of 12 beads; the disk has
        # twice the hopper's radius.
        orifice = 0.75 * radius
        # The orifice must clear the heap: a cone of the bulk volume with a 60-degree flank
        # (steeper than any heap here) is this high.
        r60 = (3 * bulk / (math.pi * math.tan(math.radians(60)))) ** (1 / 3)
        funnel_bottom = r60 * math.tan(math.radians(60)) + 4 * d0
        funnel_top = funnel_bottom + (radius - orifice) * math.tan(math.radians(60))
        chains.positions[..., 2] += funnel_top
        hopper_top = funnel_top + tube_height
        meshes.write_stl(run_dir / "hopper.stl",
                         meshes.frustum(radius, radius, funnel_top, hopper_top), "hopper")
        meshes.write_stl(run_dir / "funnel.stl",
                         meshes.frustum(orifice, radius, funnel_bottom, funnel_top), "funnel")
        meshes.write_stl(run_dir / "disk.stl", meshes.disk(2.0 * radius, 0.0), "disk")
        catch_z = -4 * d0
        variables.update(hopper_mesh="hopper.stl", funnel_mesh="funnel.stl",
                         disk_mesh="disk.stl", catch_z=catch_z,
                         max_pour_time=p.max_settle_time + p.max_rest_time + 0.5)
        z_range = (catch_z - d0, hopper_top + 2 * d0)
        max_steps = (p.max_settle_time + p.max_rest_time + 0.5) / p.dt
    domain = [[-reach, reach], [-reach, reach], list(z_range)]
    write_data_file(chains, run_dir / "chains.data", domain=domain)
    return {"variables": {k: str(v) for k, v in variables.items()},
            "max_steps": int(max_steps), "n_beads": chains.n_beads,
            "fill_packing": round(chains.packing, 4)}   # the builder's loose fill


# --- running ----------------------------------------------------------------------------------

class Progress:
    """Reads LIGGGHTS's screen output and prints the share of steps done and an ETA.

    Phases end as soon as the material is at rest, so the total is the largest possible number
    of steps and the ETA an upper bound."""

    def __init__(self, max_steps, stream=sys.stderr, every=5.0):
        self.max_steps = max(1, int(max_steps))
        self.stream = stream
        self.every = every
        self.start = time.monotonic()
        self.first_step = None
        self.last_step = None
        self.offset = 0          # steps before the deck last reset its step counter
        self.last_print = -math.inf
        self.phase = "setup"

    def feed(self, line):
        message = re.match(r"flexchain: (\w+)", line)
        if message:
            self.phase = message.group(1)
            return
        fields = line.split()
        if len(fields) >= 5 and fields[0].isdigit() and fields[1].isdigit():
            self.report(int(fields[0]))

    def report(self, step):
        # The lift deck restarts the step count at 0 when the experiment starts, after the settle.
        if self.last_step is not None and step < self.last_step:
            self.offset += self.last_step
        self.last_step = step
        step += self.offset
        if self.first_step is None:
            self.first_step = step
        now = time.monotonic()
        if now - self.last_print < self.every:
            return
        self.last_print = now
        done = step - self.first_step
        eta = "?"
        if done > 0:
            eta = _duration((now - self.start) / done * max(0, self.max_steps - step))
        share = 100.0 * min(1.0, step / self.max_steps)
        print(f"flexchain heap: {share:5.1f}% of at most {self.max_steps} steps "
              f"(step {step}, {self.phase}), ETA <= {eta}", file=self.stream, flush=True)


def _duration(seconds):
    seconds = int(round(seconds))
    return f"{seconds // 60}m{seconds % 60:02d}s" if seconds >= 60 else f"{seconds}s"


def resume_points(run_dir: Path, protocol: str) -> list:
    """Where a resumed run may start, best first: (start_phase, restart file) pairs.

    Each phase writes two alternating periodic restarts, so that one survives an interruption
    during a write; a phase boundary writes its own restart. The lift restarts from its start."""
    restart = run_dir / "restart"

    def newest_first(names):
        files = [restart / name for name in names if (restart / name).is_file()]
        return sorted(files, key=lambda f: f.stat().st_mtime, reverse=True)

    if protocol == "pour":
        return [(1, f) for f in newest_first(["pour.a.restart", "pour.b.restart"])]
    points = [(3, f) for f in newest_first(["rest.a.restart", "rest.b.restart",
                                            "lifted.restart"])]
    points += [(2, f) for f in newest_first(["settled.restart"])]
    # A restart of the relaxation (1b) resumes the settle from 1a, which finds it at rest.
    points += [(1, f) for f in newest_first(["relax.a.restart", "relax.b.restart",
                                            "settle.a.restart", "settle.b.restart"])]
    return points


def run_deck(case: HeapCase, run_dir: Path, variables: dict, nprocs: int, log_name: str,
             max_steps: int):
    """Run the case's deck once; returns (True, screen output) or (False, the error line)."""
    deck = INPUTS / f"in.heap_{case.protocol}"
    command = liggghts_command(deck, nprocs, variables, log_file=log_name)
    progress = Progress(max_steps)
    output = []
    with subprocess.Popen(command, cwd=run_dir, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                          stdin=subprocess.DEVNULL, encoding="utf-8", errors="replace",
                          bufsize=1) as process:
        for line in process.stdout:
            output.append(line)
            progress.feed(line)
    text = "".join(output)
    if process.returncode == 0 and "flexchain: finished" in text:
        return True, text
    return False, (failure(text, process.returncode, "LIGGGHTS")
                   or "LIGGGHTS ended without printing 'flexchain: finished'")


def liggghts_version(log_text: str) -> str:
    match = re.search(r"^LIGGGHTS \(Version (.*?)\)", log_text, re.MULTILINE)
    return match.group(1) if match else "unknown"


def _next_log_name(run_dir: Path) -> str:
    k = 1
    while (run_dir / f"log.resume{k}.liggghts").exists():
        k += 1
    return f"log.resume{k}.liggghts"


def case_record(case: HeapCase) -> dict:
    """The case as JSON stores it (tuples become lists), to compare with a stored one."""
    return json.loads(json.dumps(asdict(case)))


SETTLED_LINE = re.compile(r"^flexchain: settled column height (\S+) m, aspect ratio H/D (\S+)",
                          re.MULTILINE)


def settled_column(run_dir: Path) -> Optional[dict]:
    """The settled column that the lift deck printed (the newest log that has it), with its
    packing fraction; None if no log has it (the pour, or a run that never finished a settle)."""
    logs = sorted(run_dir.glob("log.*liggghts"), key=lambda f: f.stat().st_mtime, reverse=True)
    for log in logs:
        found = SETTLED_LINE.findall(log.read_text(errors="replace"))
        if found:
            height, aspect_ratio = map(float, found[-1])
            return {"settled_height_m": height, "settled_aspect_ratio": aspect_ratio}
    return None


def create_run_folder(case: HeapCase, out_dir: Path, force=False) -> dict:
    """Make `out_dir` with the built chains, the meshes, case.json and deck.vars (the deck's
    -var options, for running the deck by hand or from a batch script)."""
    case.validate()
    if out_dir.exists():
        if not force:
            raise UserError(f"{out_dir} exists: choose another --out, --force to replace it, "
                            "or --resume to continue it")
        shutil.rmtree(out_dir)
    out_dir.mkdir(parents=True)
    t0 = time.monotonic()
    prepared = prepare(case, out_dir)
    prepared["build_chains_s"] = round(time.monotonic() - t0, 2)
    write_text_atomic(out_dir / "case.json",
                      json.dumps({"case": case_record(case), "prepared": prepared}, indent=2))
    options = " ".join(f"-var {name} {value}" for name, value in prepared["variables"].items())
    write_text_atomic(out_dir / "deck.vars", options + "\n")
    return prepared


def _check_same_case(stored: dict, case: HeapCase, out_dir: Path):
    if {k: stored.get(k) for k in case_record(case)} != case_record(case):
        raise UserError(f"{out_dir} holds another case ({stored}): resume it with the same "
                        "options, or choose another --out")



def readable_restart(run_dir: Path, restart: Path) -> bool:
    """Whether serial LIGGGHTS reads `restart` (inputs/check_restart.in). The decks write every
    restart under a temporary name first, so a damaged one was damaged afterwards; LIGGGHTS may
    stop, crash or hang on it, hence the timeout (reading one takes about a second)."""
    command = liggghts_command(INPUTS / "check_restart.in", 1,
                               {"restart_in": restart.relative_to(run_dir)}, log_file="none")
    try:
        result = subprocess.run(command, cwd=run_dir, capture_output=True, encoding="utf-8",
                                errors="replace", stdin=subprocess.DEVNULL,
                                timeout=RESTART_CHECK_TIMEOUT)
    except subprocess.TimeoutExpired:
        return False
    return result.returncode == 0 and "flexchain: restart readable" in result.stdout


def _resume_point(case: HeapCase, out_dir: Path):
    """The stored preparation and the deck variables that continue `out_dir` from its best
    readable restart (none: from the start)."""
    stored = json.loads((out_dir / "case.json").read_text())
    _check_same_case(stored["case"], case, out_dir)
    for phase, restart in resume_points(out_dir, case.protocol):
        if readable_restart(out_dir, restart):
            return stored["prepared"], {"from_restart": 1, "start_phase": phase,
                                        "restart_in": restart.relative_to(out_dir)}
        print(f"flexchain heap: skipped {restart}: LIGGGHTS cannot read it", file=sys.stderr)
    return stored["prepared"], {}


def run_heap(case: HeapCase, out_dir, nprocs=2, force=False, resume=False) -> dict:
    """Build, run and measure one case in `out_dir`; returns the summary (also summary.json).
    With resume, a complete case returns its summary and a started one continues from its
    last restart."""
    out_dir = Path(out_dir)
    if force and resume:
        raise UserError("--force and --resume exclude each other")
    started = time.monotonic()
    if resume and (out_dir / "summary.json").is_file():
        summary = json.loads((out_dir / "summary.json").read_text())
        _check_same_case(summary["inputs"], case, out_dir)
        return summary
    if resume and (out_dir / "case.json").is_file():
        prepared, start = _resume_point(case, out_dir)
        log_name = _next_log_name(out_dir)
    elif resume and out_dir.exists():
        raise UserError(f"{out_dir} has no case.json: it is not a heap run folder")
    else:
        prepared = create_run_folder(case, out_dir, force)
        start, log_name = {}, "log.liggghts"

    timings = {"build_chains_s": prepared["build_chains_s"]}
    t0 = time.monotonic()
    ok, result = run_deck(case, out_dir, {**prepared["variables"], **start}, nprocs, log_name,
                          prepared["max_steps"])
    timings["liggghts_s"] = round(time.monotonic() - t0, 2)
    if not ok:
        raise UserError(f"LIGGGHTS stopped: {result} (see {out_dir / log_name})")
    loops = run_loops(result)
    timings["steps"] = sum(steps for _, _, steps, _ in loops)
    timings["bead_steps_per_s"] = round(
        sum(steps * atoms for _, _, steps, atoms in loops) / timings["liggghts_s"])

    t0 = time.monotonic()
    # In the pour, beads that rolled off the disk lie on the catch plane: not part of the heap.
    min_z = 0.0 if case.protocol == "pour" else None
    settled = settled_column(out_dir)
    if case.protocol == "lift" and settled is None:
        raise UserError(f"no log in {out_dir} reports the settled column: the deck is not "
                        f"{INPUTS / 'in.heap_lift'} of this version")
    measurement = analyse_dump(out_dir / "final.dump", out_dir, min_z=min_z, base_z=0.0,
                               settled_height=settled["settled_height_m"] if settled else None)
    if settled:
        # the volume fraction of the settled column: N V_bead / (pi R^2 H)
        radius = float(prepared["variables"]["cylinder_radius"])
        measurement["settled_aspect_ratio"] = settled["settled_aspect_ratio"]
        measurement["settled_packing"] = (case.n_beads * bead_volume(bead_diameter())
                                          / (math.pi * radius**2 * settled["settled_height_m"]))
    from flexchain_tools.paraview import write_run_paraview   # vtk only when it is needed
    write_run_paraview(out_dir)   # chains.pvd and vtp/: the chains for ParaView
    timings["analysis_s"] = round(time.monotonic() - t0, 2)
    timings["total_s"] = round(time.monotonic() - started, 2)
    summary = {
        "status": "complete",
        "inputs": {**case_record(case), "nprocs": nprocs, "variables": prepared["variables"]},
        "outputs": measurement,
        "timings": timings,
        "liggghts_version": liggghts_version(result),
    }
    write_text_atomic(out_dir / "summary.json", json.dumps(summary, indent=2))
    return summary
