"""Random self-avoiding bead chains in a container, written as a LIGGGHTS data file.

Chains grow as random walks, all chains one bead per round, vectorised over the chains. Each new
bead sits one bond length `diameter + gap` from the tip, in a direction drawn uniformly on the
spherical cap that keeps the bend angle at the tip at least `theta0`: the turn t between a link
and the previous one (t = 180 deg - bend angle) has the density
    p(t) = sin(t) / (1 - cos(t_max))  on  0 <= t <= t_max = 180 deg - theta0,
i.e. cos(t) is uniform on [cos(t_max), 1], with the mean (sin t_max - t_max cos t_max)/(1 - cos
t_max): 26.4 deg for theta0 = 140 deg; the twist about the previous link is uniform. The second
bead's direction is uniform on the sphere. The accepted beads follow p(t) where rejections are
rare (a dilute fill); where they are common, which candidates survive depends on their
direction (200 chains of 12 at a packing of 0.15: a mean turn of 28.2 deg).

A candidate is accepted if it lies inside the container and overlaps no placed bead (a cell grid
of side one diameter: only the 27 surrounding cells are searched) and no candidate accepted in
the same round (a KD-tree of that round's candidates). A chain whose tip keeps failing backs off one bead at a time and, after too
many back-offs, starts again near the top of the region. The chains start below the height that
holds them at the requested packing fraction; when progress stalls that top rises by a diameter,
up to the container's height. The number of rounds is bounded, so it never hangs.

A fill taller than SLAB_ASPECT container widths (at the requested packing) grows in slabs of
that height, one on top of the other, each from its own set of chains: the stalled growth rises
by a diameter per window, and every chain not yet grown is tried in every round, so a single
tall fill costs rounds and chains at once (the lab's 34,000 beads in its 16 mm tube took 19 min
as one fill; in 8 slabs, 98 s). No chain crosses from one slab into the next.
A caller may also ask for slabs of a given number of chains (the fed funnel pours its fill in
such portions, docs/heaps.md). Chains are numbered slab by slab, from the bottom.

Conventions: SI units, the container's axis is z, its base at z = 0, centred on x = y = 0.
"""
import math
from dataclasses import dataclass
from typing import Optional, Union

import numpy as np
from scipy.spatial import cKDTree

from flexchain_tools.core.atomic import atomic_path
from flexchain_tools.core.errors import UserError

# The volume fraction that the workflows (heap, bench packing) ask the builder for: as dense as
# random growth gets, which shortens the fall of the loose fill. It stalls below: measured on
# 2,400 beads in a 9.5 mm tube, 0.29 for free beads, 0.155 for chains of 12 and 0.13 for chains
# of 24 (against 0.12, 0.10 and 0.095 when asked for 0.12). Containers are sized for
# LOOSEST_GROWTH, below the loosest fill the growth ends at.
BUILD_PACKING = 0.3
LOOSEST_GROWTH = 0.09
CELL_CAPACITY = 8          # centres at least one diameter apart: at most 8 in a cube of side d
CANDIDATES_PER_ROUND = 4   # proposals per chain and round, more when few chains are left:
CANDIDATES_PER_ROUND_MAX = 16
CANDIDATES_BUDGET = 10000  # about this many candidates per round
FAILS_BEFORE_BACKOFF = 3   # rounds without an accepted bead before the tip is removed
BACKOFFS_BEFORE_RESTART = 12
STALL_PROGRESS = 0.25      # a window of M + 10 rounds placing less than this share of the
                           # missing beads raises the top by one diameter
SLAB_ASPECT = 20           # container widths: the tallest fill grown at once, at the requested
                           # packing (a lift of H/D 10 in one slab)
ANGLE_MARGIN = 1e-9        # rad: keeps the bend angle above theta0 despite rounding


@dataclass(frozen=True)
class Cylinder:
    """A vertical cylinder of `radius` and `height` (m), axis z through x = y = 0, base at z = 0."""
    radius: float
    height: float

    def validate(self, diameter):
        if not (self.radius > 0 and self.height > 0):
            raise UserError(f"the cylinder needs a positive radius and height, got radius "
                            f"{self.radius} m and height {self.height} m")
        if self.radius < diameter / 2 or self.height < diameter:
            raise UserError(f"a bead of diameter {diameter} m does not fit in a cylinder of radius "
                            f"{self.radius} m and height {self.height} m")

    @property
    def area(self) -> float:
        return math.pi * self.radius**2

    @property
    def width(self) -> float:
        return 2 * self.radius

    def above(self, z) -> "Cylinder":
        """The part of the cylinder above height z, with its base moved to z = 0."""
        return Cylinder(self.radius, self.height - z)

    def bounds(self) -> np.ndarray:
        return np.array([[-self.radius, self.radius], [-self.radius, self.radius],
                         [0.0, self.height]])

    def inside(self, points, margin, top) -> np.ndarray:
        """Which points lie at least `margin` inside the cylinder cut at height `top`."""
        r2 = points[:, 0]**2 + points[:, 1]**2
        z = points[:, 2]
        return (r2 <= (self.radius - margin)**2) & (z >= margin) & (z <= top - margin)

    def sample(self, rng, n, margin, bottom, top) -> np.ndarray:
        """n random points at least `margin` inside the cylinder, between heights bottom and top."""
        r = (self.radius - margin) * np.sqrt(rng.random(n))
        phi = rng.random(n) * 2 * math.pi
        low = max(bottom, margin)
        z = low + rng.random(n) * (top - margin - low)
        return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])

    def describe(self) -> str:
        return f"cylinder of radius {self.radius:g} m and height {self.height:g} m"


@dataclass(frozen=True)
class Box:
    """A box of sides `lx`, `ly`, `lz` (m), centred on x = y = 0, base at z = 0."""
    lx: float
    ly: float
    lz: float

    @property
    def height(self) -> float:
        return self.lz

    def validate(self, diameter):
        if not (self.lx > 0 and self.ly > 0 and self.lz > 0):
            raise UserError(f"the box needs positive sides, got {self.lx} x {self.ly} x "
                            f"{self.lz} m")
        if min(self.lx, self.ly, self.lz) < diameter:
            raise UserError(f"a bead of diameter {diameter} m does not fit in a box of "
                            f"{self.lx} x {self.ly} x {self.lz} m")

    @property
    def area(self) -> float:
        return self.lx * self.ly

    @property
    def width(self) -> float:
        return min(self.lx, self.ly)

    def above(self, z) -> "Box":
        """The part of the box above height z, with its base moved to z = 0."""
        return Box(self.lx, self.ly, self.lz - z)

    def bounds(self) -> np.ndarray:
        return np.array([[-self.lx / 2, self.lx / 2], [-self.ly / 2, self.ly / 2], [0.0, self.lz]])

    def inside(self, points, margin, top) -> np.ndarray:
        return ((np.abs(points[:, 0]) <= self.lx / 2 - margin)
                & (np.abs(points[:, 1]) <= self.ly / 2 - margin)
                & (points[:, 2] >= margin) & (points[:, 2] <= top - margin))

    def sample(self, rng, n, margin, bottom, top) -> np.ndarray:
        low = np.array([-self.lx / 2 + margin, -self.ly / 2 + margin, max(bottom, margin)])
        high = np.array([self.lx / 2 - margin, self.ly / 2 - margin, top - margin])
        return low + rng.random((n, 3)) * (high - low)

    def describe(self) -> str:
        return f"box of {self.lx:g} x {self.ly:g} x {self.lz:g} m"


Container = Union[Cylinder, Box]


@dataclass
class ChainSet:
    """Built chains: `positions[c, j]` is the centre (m) of bead j of chain c."""
    positions: np.ndarray
    diameter: float
    density: float
    gap: float
    l0: float
    theta0_deg: float
    container: Container
    fill_height: float
    packing: float
    seed: int

    @property
    def n_chains(self) -> int:
        return self.positions.shape[0]

    @property
    def chain_length(self) -> int:
        return self.positions.shape[1]

    @property
    def n_beads(self) -> int:
        return self.n_chains * self.chain_length

    @property
    def n_bonds(self) -> int:
        return self.n_chains * (self.chain_length - 1)

    @property
    def n_angles(self) -> int:
        return self.n_chains * max(self.chain_length - 2, 0)

    def atom_ids(self) -> np.ndarray:
        """Atom ids (from 1), chain by chain, shape (n_chains, M)."""
        return np.arange(1, self.n_beads + 1).reshape(self.n_chains, self.chain_length)

    def molecule_ids(self) -> np.ndarray:
        """The molecule id of each bead, in atom-id order: chain c (from 0) has molecule c + 1."""
        return np.repeat(np.arange(1, self.n_chains + 1), self.chain_length)

    def bonds(self) -> np.ndarray:
        """Atom-id pairs (i, i + 1) of each link, shape (n_bonds, 2)."""
        ids = self.atom_ids()
        return np.column_stack([ids[:, :-1].ravel(), ids[:, 1:].ravel()])

    def angles(self) -> np.ndarray:
        """Atom-id triples (i - 1, i, i + 1), the middle one the vertex, shape (n_angles, 3)."""
        ids = self.atom_ids()
        return np.column_stack([ids[:, :-2].ravel(), ids[:, 1:-1].ravel(), ids[:, 2:].ravel()])

    def default_domain(self) -> np.ndarray:
        """The container's bounds widened by one bead diameter on each side, shape (3, 2)."""
        return self.container.bounds() + np.array([-1.0, 1.0]) * self.diameter


def bead_volume(diameter: float) -> float:
    return math.pi * diameter**3 / 6


def chains_for_fill_height(fill_height, chain_length, container, diameter=2e-3,
                           packing=0.15) -> int:
    """The number of chains that fill `container` up to `fill_height` (m) at volume fraction
    `packing`."""
    if not fill_height > 0:
        raise UserError(f"the fill height must be positive, got {fill_height} m")
    if fill_height > container.height:
        raise UserError(f"the fill height {fill_height:g} m exceeds the container height "
                        f"{container.height:g} m")
    return int(packing * container.area * fill_height / (bead_volume(diameter) * chain_length))


def _check_options(n_chains, chain_length, container, diameter, density, gap, l0, theta0_deg,
                   packing):
    if not (isinstance(chain_length, (int, np.integer)) and chain_length >= 1):
        raise UserError(f"the chain length M must be an integer of at least 1, got {chain_length}")
    if not (isinstance(n_chains, (int, np.integer)) and n_chains >= 1):
        raise UserError(f"the number of chains must be an integer of at least 1, got {n_chains}")
    for name, value in (("bead diameter", diameter), ("density", density)):
        if not value > 0:
            raise UserError(f"the {name} must be positive, got {value}")
    if not l0 >= 0:
        raise UserError(f"l0 (the largest gap of a link) must be >= 0 m, got {l0}")
    if not 0 <= gap <= l0:
        raise UserError(f"the initial gap must lie in [0, l0] = [0, {l0:g}] m, got {gap}")
    if not 0 <= theta0_deg <= 180:
        raise UserError(f"theta0 (the smallest bend angle) must lie in [0, 180] deg, got "
                        f"{theta0_deg}")
    if not 0 < packing <= 0.3:
        raise UserError(f"the packing fraction must lie in (0, 0.3] (random growth jams above "
                        f"that), got {packing}")
    container.validate(diameter)


def build_chains(n_chains: int, chain_length: int, container: Container, diameter: float = 2e-3,
                 density: float = 7850.0, gap: float = 0.5e-3, l0: float = 1e-3,
                 theta0_deg: float = 140.0, packing: float = 0.15, seed: int = 1,
                 max_rounds: Optional[int] = None,
                 slab_chains: Optional[int] = None) -> ChainSet:
    """Grow `n_chains` random chains of `chain_length` beads in the bottom of `container`.

    The chains start in the part of the container below the height at which the beads' volume
    fraction is `packing` (at least three diameters). When the growth stalls there (a window of
    M + 10 rounds places less than a quarter of the missing beads), that top rises by one
    diameter, up to the container's height. A fill taller than SLAB_ASPECT container widths
    grows in slabs of about equal numbers of chains, each on top of the one below; with
    `slab_chains`, every slab but the last has that many chains, whatever the height.
    Chains are numbered slab by slab, from the bottom slab up.
    Raises UserError if the first height is above the container, or if a slab's growth does not
    finish within `max_rounds` rounds (default: 60 M + 400 plus the rounds for rising to the
    container's top).
    """
    _check_options(n_chains, chain_length, container, diameter, density, gap, l0, theta0_deg,
                   packing)
    volume = n_chains * chain_length * bead_volume(diameter)
    fill_height = _start_height(n_chains * chain_length, diameter, packing, container.area)
    if fill_height > container.height:
        raise UserError(
            f"{n_chains} chains of {chain_length} beads do not fit in the {container.describe()}: "
            f"at the builder's packing fraction {packing:g} they fill {fill_height:.4g} m; "
            f"use fewer beads, a larger container or a higher --packing (at most 0.3)")
    rng = np.random.default_rng(seed)
    if slab_chains is None:
        slabs = min(math.ceil(fill_height / (SLAB_ASPECT * container.width)), n_chains)
        counts = np.diff(np.round(np.linspace(0, n_chains, slabs + 1)).astype(int))
    else:
        if not (isinstance(slab_chains, (int, np.integer)) and slab_chains >= 1):
            raise UserError(f"the chains per slab must be an integer of at least 1, got "
                            f"{slab_chains}")
        counts = np.diff([*range(0, n_chains, slab_chains), n_chains])
    parts, base = [], 0.0
    for count in counts:
        room = container.above(base)
        top = min(_start_height(count * chain_length, diameter, packing, room.area), room.height)
        grower = _Grower(count, chain_length, room, top, diameter, bond=diameter + gap,
                         max_turn=math.radians(180.0 - theta0_deg), rng=rng)
        rounds = grower.default_max_rounds() if max_rounds is None else max_rounds
        if not grower.run(rounds):
            placed = sum(part.shape[0] for part in parts) * chain_length
            raise UserError(
                f"could not place {n_chains} chains of {chain_length} beads in the "
                f"{container.describe()} within {rounds} rounds ({placed + grower.placed_beads()} "
                f"of {n_chains * chain_length} beads placed, filling up to "
                f"{base + grower.top:.4g} m; random growth reaches a volume fraction of at most "
                f"about 0.3 for free beads and 0.13 to 0.16 for chains); use fewer beads or a "
                f"larger container")
        part = grower.positions.reshape(count, chain_length, 3) + [0.0, 0.0, base]
        parts.append(part)
        base = float(part[..., 2].max() + diameter / 2)
    positions = np.concatenate(parts)
    return ChainSet(positions, diameter, density, gap, l0, theta0_deg, container, base,
                    volume / (container.area * base), seed)


def _start_height(n_beads, diameter, packing, area) -> float:
    """The height (m) below which `n_beads` fill a container's cross-section `area` (m^2) at
    volume fraction `packing`, and at least three bead diameters: where their growth starts."""
    return max(n_beads * bead_volume(diameter) / (packing * area), 3 * diameter)


class _Grower:
    """The state of the growth: bead positions, chain lengths and the cell grid of placed beads."""

    def __init__(self, n_chains, chain_length, container, top, diameter, bond, max_turn, rng):
        self.n_chains, self.m = n_chains, chain_length
        self.container, self.top, self.d, self.bond, self.rng = container, top, diameter, bond, rng
        self.cos_max_turn = math.cos(max(max_turn - ANGLE_MARGIN, 0.0))
        self.positions = np.full((n_chains * chain_length, 3), np.nan)
        self.length = np.zeros(n_chains, dtype=np.int64)
        self.fails = np.zeros(n_chains, dtype=np.int64)
        self.backoffs = np.zeros(n_chains, dtype=np.int64)
        self.restarted = np.zeros(n_chains, dtype=bool)
        self.stall_rounds = chain_length + 10
        bounds = container.bounds()
        self.origin = bounds[:, 0]
        self.shape = np.maximum(np.ceil((bounds[:, 1] - bounds[:, 0]) / diameter).astype(int), 1)
        self.slots = np.full((int(np.prod(self.shape)), CELL_CAPACITY), -1, dtype=np.int64)
        self.cell_of = np.full(n_chains * chain_length, -1, dtype=np.int64)
        self.slot_of = np.full(n_chains * chain_length, -1, dtype=np.int64)
        offsets = np.array(np.meshgrid([-1, 0, 1], [-1, 0, 1], [-1, 0, 1], indexing="ij"))
        self.offsets = offsets.reshape(3, -1).T

    def placed_beads(self) -> int:
        return int(self.length.sum())

    def default_max_rounds(self) -> int:
        """60 M + 400 rounds, plus those of rising to the container's top."""
        rises = math.ceil((self.container.height - self.top) / self.d)
        return 60 * self.m + 400 + rises * self.stall_rounds

    def run(self, max_rounds) -> bool:
        total = self.n_chains * self.m
        window_start = 0
        for round_ in range(max_rounds):
            active = np.flatnonzero(self.length < self.m)
            if active.size == 0:
                return True
            self._round(active)
            if (round_ + 1) % self.stall_rounds == 0:
                # slow progress: the space below the top is used up; open a new layer
                placed = self.placed_beads()
                if placed - window_start < STALL_PROGRESS * (total - window_start):
                    self.top = min(self.top + self.d, self.container.height)
                window_start = placed
        return bool((self.length == self.m).all())

    def _cells(self, points) -> np.ndarray:
        """Integer cell coordinates (n, 3), clipped to the grid."""
        cells = np.floor((points - self.origin) / self.d).astype(np.int64)
        return np.clip(cells, 0, self.shape - 1)

    def _flat(self, cells) -> np.ndarray:
        return (cells[..., 0] * self.shape[1] + cells[..., 1]) * self.shape[2] + cells[..., 2]

    def _propose(self, active, k) -> np.ndarray:
        """k candidate positions per active chain, shape (n, k, 3)."""
        n = active.size
        length = self.length[active]
        candidates = np.empty((n, k, 3))
        fresh = length == 0
        if fresh.any():
            # first starts anywhere below the top; restarts in the top layer, where room is left
            bottom = np.where(self.restarted[active[fresh]], self.top - 4 * self.d, 0.0)
            for low in np.unique(bottom):
                rows = np.flatnonzero(fresh)[bottom == low]
                points = self.container.sample(self.rng, rows.size * k, self.d / 2, low, self.top)
                candidates[rows] = points.reshape(-1, k, 3)
        growing = ~fresh
        if growing.any():
            chains = active[growing]
            tip = chains * self.m + self.length[chains] - 1
            axis = np.tile([0.0, 0.0, 1.0], (chains.size, 1))
            cos_low = np.full(chains.size, -1.0)    # second bead: any direction
            bent = self.length[chains] >= 2
            previous = self.positions[tip[bent]] - self.positions[tip[bent] - 1]
            axis[bent] = previous / np.linalg.norm(previous, axis=1)[:, None]
            cos_low[bent] = self.cos_max_turn
            directions = _cap_directions(self.rng, axis, cos_low, k)
            candidates[growing] = self.positions[tip][:, None, :] + self.bond * directions
        return candidates

    def _free(self, points, exclude) -> np.ndarray:
        """Which points are inside the container and overlap no placed bead except `exclude`."""
        ok = self.container.inside(points, self.d / 2, self.top)
        neighbour_cells = self._flat(np.clip(self._cells(points)[:, None, :] + self.offsets, 0,
                                             self.shape - 1))
        ids = self.slots[neighbour_cells].reshape(points.shape[0], -1)
        rows, cols = np.nonzero((ids >= 0) & (ids != exclude[:, None]))
        others = ids[rows, cols]
        close = np.sum((self.positions[others] - points[rows])**2, axis=1) < self.d**2
        ok[rows[close]] = False
        return ok

    def _round(self, active):
        k = int(np.clip(CANDIDATES_BUDGET // active.size, CANDIDATES_PER_ROUND,
                        CANDIDATES_PER_ROUND_MAX))
        candidates = self._propose(active, k)
        length = self.length[active]
        tip = np.where(length > 0, active * self.m + length - 1, -1)
        ok = self._free(candidates.reshape(-1, 3), np.repeat(tip, k)).reshape(-1, k)
        found = ok.any(axis=1)
        chosen = candidates[found, np.argmax(ok[found], axis=1)]
        chains = active[found]
        # Candidates of one round may overlap each other: of each close pair keep the first.
        pairs = cKDTree(chosen).query_pairs(self.d, output_type="ndarray")
        keep = np.ones(chains.size, dtype=bool)
        keep[pairs.max(axis=1) if pairs.size else []] = False
        self._insert(chains[keep], chosen[keep])
        failed = np.setdiff1d(active, chains[keep], assume_unique=True)
        self.fails[failed] += 1
        self._back_off(failed[self.fails[failed] >= FAILS_BEFORE_BACKOFF])

    def _insert(self, chains, points):
        beads = chains * self.m + self.length[chains]
        self.positions[beads] = points
        self.length[chains] += 1
        self.fails[chains] = 0
        cells = self._flat(self._cells(points))
        remaining = np.arange(beads.size)
        while remaining.size:   # one bead per cell at a time, so that slots stay distinct
            _, first = np.unique(cells[remaining], return_index=True)
            take = remaining[first]
            slot = np.argmax(self.slots[cells[take]] < 0, axis=1)
            if not (self.slots[cells[take], slot] < 0).all():
                raise RuntimeError("chain builder: a grid cell holds more beads than possible")
            self.slots[cells[take], slot] = beads[take]
            self.cell_of[beads[take]], self.slot_of[beads[take]] = cells[take], slot
            remaining = np.delete(remaining, first)

    def _back_off(self, chains):
        """Remove the tip of each chain; chains that backed off too often start again."""
        if chains.size == 0:
            return
        self.fails[chains] = 0
        self.backoffs[chains] += 1
        restart = self.backoffs[chains] > BACKOFFS_BEFORE_RESTART
        starts = chains[~restart & (self.length[chains] > 0)]
        self._remove(starts * self.m + self.length[starts] - 1)
        self.length[starts] -= 1
        for chain in chains[restart]:
            self._remove(chain * self.m + np.arange(self.length[chain]))
        self.length[chains[restart]] = 0
        self.backoffs[chains[restart]] = 0
        self.restarted[chains[restart]] = True

    def _remove(self, beads):
        self.slots[self.cell_of[beads], self.slot_of[beads]] = -1
        self.positions[beads] = np.nan
        self.cell_of[beads] = -1


def _cap_directions(rng, axis, cos_low, k) -> np.ndarray:
    """k unit vectors per row, uniform on the cap of directions whose cosine with `axis` is at
    least `cos_low`, shape (n, k, 3)."""
    n = axis.shape[0]
    cos_t = 1.0 - rng.random((n, k)) * (1.0 - cos_low[:, None])
    sin_t = np.sqrt(np.clip(1.0 - cos_t**2, 0.0, None))
    phi = rng.random((n, k)) * 2 * math.pi
    helper = np.where(np.abs(axis[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    e1 = np.cross(axis, helper)
    e1 /= np.linalg.norm(e1, axis=1)[:, None]
    e2 = np.cross(axis, e1)
    return (cos_t[..., None] * axis[:, None, :]
            + (sin_t * np.cos(phi))[..., None] * e1[:, None, :]
            + (sin_t * np.sin(phi))[..., None] * e2[:, None, :])


def write_data_file(chain_set: ChainSet, path, domain=None, extra_bonds_per_atom: int = 0,
                    fixed_beads=None):
    """Write `chain_set` as a LIGGGHTS data file for `atom_style hybrid granular molecular`.

    `domain` is the simulation box ((xlo, xhi), (ylo, yhi), (zlo, zhi)) in m; by default the
    container widened by one bead diameter. Bond and angle types are declared even without bonds
    (M = 1), so that one deck reads every chain length. The file appears atomically.
    The Atoms lines are `id type x y z diameter density molecule`: LIGGGHTS's hybrid style reads
    id type x y z, then each sub-style's own values (granular: diameter density; molecular:
    molecule). LAMMPS's `atom_style hybrid sphere angle` reads the same columns, so the bench's
    LAMMPS case reads this file too. `fixed_beads` (n, 3) are centres of beads of the same kind
    that belong to no chain (a rough base, rough_base.py): they follow the chains' beads, with
    molecule id 0.
    """
    domain = chain_set.default_domain() if domain is None else np.asarray(domain, float)
    if domain.shape != (3, 2) or not (domain[:, 0] < domain[:, 1]).all():
        raise UserError(f"the domain must be xlo xhi ylo yhi zlo zhi with lo < hi, got "
                        f"{domain.ravel().tolist()}")
    points = chain_set.positions.reshape(-1, 3)
    molecules = chain_set.molecule_ids()
    if fixed_beads is not None and len(fixed_beads):
        points = np.vstack([points, fixed_beads])
        molecules = np.concatenate([molecules, np.zeros(len(fixed_beads), dtype=int)])
    if (points < domain[:, 0]).any() or (points > domain[:, 1]).any():
        raise UserError("the domain does not contain every bead")
    if extra_bonds_per_atom < 0:
        raise UserError(f"extra bonds per atom must be >= 0, got {extra_bonds_per_atom}")
    c = chain_set
    header = [
        f"LIGGGHTS data file: {c.n_chains} chains of {c.chain_length} beads, d = {c.diameter:g} m, "
        f"gap = {c.gap:g} m, theta0 = {c.theta0_deg:g} deg, seed {c.seed} (flexchain build-chains)",
        "",
        f"{len(points)} atoms",
        f"{c.n_bonds} bonds",
        f"{c.n_angles} angles",
        "",
        "1 atom types",
        "1 bond types",
        "1 angle types",
        f"{extra_bonds_per_atom} extra bond per atom",
        "",
    ]
    header += [f"{float(lo)!r} {float(hi)!r} {axis}lo {axis}hi"
               for (lo, hi), axis in zip(domain, "xyz")]
    n = len(points)
    atoms = np.column_stack([np.arange(1, n + 1), np.ones(n), points, np.full(n, c.diameter),
                             np.full(n, c.density), molecules])
    with atomic_path(path) as temporary, open(temporary, "w") as out:
        out.write("\n".join(header) + "\n\nAtoms\n\n")
        np.savetxt(out, atoms, fmt="%d %d %.17g %.17g %.17g %.17g %.17g %d")
        if c.n_bonds:
            out.write("\nBonds\n\n")
            bonds = c.bonds()
            np.savetxt(out, np.column_stack([np.arange(1, len(bonds) + 1), np.ones(len(bonds)),
                                             bonds]), fmt="%d")
        if c.n_angles:
            out.write("\nAngles\n\n")
            angles = c.angles()
            np.savetxt(out, np.column_stack([np.arange(1, len(angles) + 1),
                                             np.ones(len(angles)), angles]), fmt="%d")
