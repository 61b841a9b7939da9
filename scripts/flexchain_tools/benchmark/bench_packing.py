"""The settled packing that every case of `flexchain bench` starts from, built once and cached.

Chains of M beads grow in a square box (chain_builder) and settle under gravity onto the floor,
between the box's four side walls, with inputs/bench/in.bench: first soft (presets.SETTLE_KN =
1e4 N/m, dt = 8.1e-6 s; a static overlap is then about 4e-7 m under a dozen layers), then for
STIFF_SETTLE_TIME at the model's own stiffness, which releases the soft overlaps. The unlinked
cases use a packing of their own (M = 1, as many beads): removing the links from the settled
chains would release the link tension that holds their contacts (nearly 90% open within 1000
steps). The cache folder holds
  packing.data            the settled beads, read by LIGGGHTS (atom_style hybrid granular
                          molecular) and LAMMPS (atom_style hybrid sphere angle) alike
  packing.json            what was built, written last: its presence means the cache is complete
in a folder named after a hash of the request and of the files that shape the result, under
cache_root(): $FLEXCHAIN_CACHE_DIR, else $XDG_CACHE_HOME/flexchain, else ~/.cache/flexchain (the
rule of the build's tarball cache too, CMakeLists.txt).
"""
import hashlib
import json
import math
import os
import shutil
import tempfile
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

from flexchain_tools.core.atomic import write_text_atomic
from flexchain_tools.core.cache import cache_root
from flexchain_tools.core.checkout import INPUTS
from flexchain_tools.core.errors import UserError
from flexchain_tools.measure.dump import read_snapshot
from flexchain_tools.model import chain_builder
from flexchain_tools.model.chain_builder import (BUILD_PACKING, LOOSEST_GROWTH, Box, bead_volume,
                                                 build_chains, write_data_file)
from flexchain_tools.model.model_settings import MODEL_SETTINGS, read_model_settings
from flexchain_tools.model.presets import SETTLE_KN, stable_time_step
from flexchain_tools.running.liggghts import run_liggghts
from flexchain_tools.running.run_log import LiggghtsError, thermo_tables

BENCH_DECK = INPUTS / "bench" / "in.bench"
SETTLED_PACKING = 0.6     # volume fraction assumed when sizing the box
STIFF_SETTLE_TIME = 0.05  # s at the model's stiffness after the soft settle
# Files whose content shapes the packing: a change to any of them makes a new cache entry.
SHAPING_FILES = (BENCH_DECK, MODEL_SETTINGS, Path(__file__), Path(chain_builder.__file__))


@dataclass(frozen=True)
class PackingRequest:
    beads: int            # requested; rounded down to whole chains
    chain_length: int = 24
    seed: int = 1

    def validate(self):
        if self.chain_length < 1:
            raise UserError(f"the chain length must be at least 1, got {self.chain_length}")
        if self.beads < self.chain_length:
            raise UserError(f"--beads must be at least one chain of {self.chain_length} beads, "
                            f"got {self.beads}")


@dataclass(frozen=True)
class Packing:
    folder: Path
    beads: int
    chains: int
    chain_length: int
    half_width: float     # the side walls stand at x, y = +-half_width (m)
    height: float         # the settled packing's top (m)
    kinetic_energy: float  # J, all beads, at the end of the settle

    def path(self, name) -> Path:
        return self.folder / name


def _cache_key(request: PackingRequest) -> str:
    digest = hashlib.sha256(json.dumps(asdict(request), sort_keys=True).encode())
    for path in SHAPING_FILES:
        digest.update(path.read_bytes())
    digest.update(repr((SETTLE_KN, stable_time_step(SETTLE_KN))).encode())   # from presets.py
    return digest.hexdigest()[:16]


def box_side(beads: int, diameter: float) -> float:
    """The side of a square box that the settled beads fill to half its side (m), rounded up to
    a millimetre: a heap-like bed, several layers deep."""
    volume = beads * bead_volume(diameter) / SETTLED_PACKING
    return math.ceil((2.0 * volume) ** (1 / 3) * 1e3) / 1e3


def packing(request: PackingRequest, nprocs: int = 2, log=print) -> Packing:
    """The cached packing for `request`, built (and settled on `nprocs` ranks) if missing."""
    request.validate()
    folder = cache_root() / "bench-packings" / (
        f"N{request.beads}-M{request.chain_length}-seed{request.seed}-{_cache_key(request)}")
    if (folder / "packing.json").is_file():
        meta = json.loads((folder / "packing.json").read_text())
        log(f"packing: reusing {folder}")
        return Packing(folder=folder, **meta["packing"])
    log(f"packing: building {request.beads} beads in chains of {request.chain_length} "
        f"(once; cached in {folder})")
    started = time.monotonic()
    folder.parent.mkdir(parents=True, exist_ok=True)
    # Built in a private folder, renamed into place when complete: never a partial cache entry.
    work = Path(tempfile.mkdtemp(dir=folder.parent, prefix=f".{folder.name}."))
    try:
        result = _build(request, work, nprocs)
        write_text_atomic(work / "packing.json", json.dumps(
            {"request": asdict(request), "packing": result,
             "build_seconds": round(time.monotonic() - started, 1)}, indent=2) + "\n")
        if folder.exists():          # built meanwhile by another bench run
            shutil.rmtree(work)
        else:
            os.replace(work, folder)
    except BaseException:
        shutil.rmtree(work, ignore_errors=True)
        raise
    log(f"packing: built in {time.monotonic() - started:.0f} s")
    return Packing(folder=folder, **result)


def _build(request: PackingRequest, work: Path, nprocs: int) -> dict:
    model = read_model_settings()
    diameter, density = model["d0"], model["density"]
    n_chains = request.beads // request.chain_length
    beads = n_chains * request.chain_length
    side = box_side(beads, diameter)
    fill = beads * bead_volume(diameter) / (LOOSEST_GROWTH * side**2)
    box = Box(side, side, fill + 4 * diameter)
    chains = build_chains(n_chains, request.chain_length, box, diameter=diameter,
                          density=density, packing=BUILD_PACKING, seed=request.seed)
    # Falling from the top of the column takes sqrt(2 h/g); twice that, and 0.1 s to calm down,
    # soft. Then STIFF_SETTLE_TIME at the model's own stiffness, which releases the soft overlaps.
    soft_time = 2.0 * math.sqrt(2.0 * chains.fill_height / model["gravity"]) + 0.1
    soft_dt = stable_time_step(SETTLE_KN)
    settled = _settle(chains, work, "soft", side, soft_time,
                      {"kn": SETTLE_KN, "kt": SETTLE_KN, "dt": soft_dt}, nprocs, soft_dt)
    settled = _settle(settled, work, "stiff", side, STIFF_SETTLE_TIME, {}, nprocs,
                      dt=model["dt"])
    atoms_z = settled.positions[..., 2]
    height = float(atoms_z.max()) + diameter / 2
    # The domain: the box, one diameter of room at the sides, the bed's height twice over.
    half = side / 2 + diameter
    domain = [[-half, half], [-half, half], [-diameter, 2.0 * height + 2 * diameter]]
    write_data_file(settled, work / "packing.data", domain=domain)
    kinetic = _last_thermo(work / "log.settle-stiff", "KinEng")
    return {"beads": settled.n_beads, "chains": n_chains, "chain_length": request.chain_length,
            "half_width": side / 2, "height": height, "kinetic_energy": kinetic}


def _settle(chains, work: Path, phase: str, side: float, duration: float, overrides: dict,
            nprocs: int, dt: float):
    """Run in.bench for `duration` (s) from `chains`; return the chains at their new positions."""
    data = f"{phase}.data"
    write_data_file(chains, work / data)
    variables = {"inputs": INPUTS, "data_file": data, "half_width": side / 2, "warmup": 0,
                 "steps": int(duration / dt), "save": 1, "thermo_every": 5000, **overrides}
    try:
        run_liggghts(BENCH_DECK, work, nprocs=nprocs, variables=variables,
                     log_file=f"log.settle-{phase}")
    except LiggghtsError as error:
        raise UserError(f"settling the bench packing ({phase}) failed: {error.message} "
                        f"(log: {work / f'log.settle-{phase}'})") from error
    atoms = read_snapshot(work / "settled.dump").atoms.sort_values("id")
    (work / data).unlink()
    (work / "settled.dump").unlink()
    return replace(chains, positions=atoms[["x", "y", "z"]].to_numpy().reshape(
        chains.positions.shape))


def _last_thermo(log_path: Path, column: str) -> float:
    table = thermo_tables(log_path.read_text(errors="replace"))[-1]
    return float(table[column].iloc[-1])
