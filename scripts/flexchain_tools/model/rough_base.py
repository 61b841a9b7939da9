"""A rough base: a random monolayer of fixed beads lying on a flat disk.

A bead that lands on a flat wall rolls on, decelerated only by rolling resistance at about
(5/7) mu_r g (2 m/s^2 at mu_r = 0.3): a free bead arriving at 0.5 m/s rolls about 6 cm, off any
disk of a heap's size. On a layer of fixed beads it is caught in the hollows between them, as on
the glued bead layers of laboratory heap bases. The layer is random, not a lattice, so that it
imposes no crystal order on a heap of equal beads above it.

The centres come from random sequential adsorption: candidate centres, uniform on the disk, are
kept when they lie at least one bead diameter from every kept centre, until `coverage` (the
area share of the beads' cross-sections) is reached or candidates stop fitting. Random
sequential adsorption of equal disks jams at a coverage of 0.547; below it, some hollows reach
down to the plate.
"""
import math

import numpy as np
from scipy.spatial import cKDTree

from flexchain_tools.core.errors import UserError

JAMMING_COVERAGE = 0.547        # random sequential adsorption of equal disks
DEFAULT_COVERAGE = 0.5
BASE_MOLECULE = 0               # the molecule id of the base's beads in data files and dumps


def rough_base(radius: float, diameter: float, coverage: float = DEFAULT_COVERAGE,
               seed: int = 1) -> np.ndarray:
    """Centres (n, 3) of a random monolayer of beads of `diameter` on a disk of `radius` (m)
    at z = 0, the beads resting on it (centres at z = diameter / 2), each bead wholly inside
    the disk."""
    if not 0 < coverage < JAMMING_COVERAGE:
        raise UserError(f"the rough base's coverage must lie in (0, {JAMMING_COVERAGE}), got "
                        f"{coverage}")
    if not radius > diameter:
        raise UserError(f"a rough base of radius {radius} m holds no bead of diameter {diameter} m")
    rng = np.random.default_rng(seed)
    reach = radius - diameter / 2
    target = int(coverage * radius**2 / (diameter / 2)**2)
    kept = np.empty((0, 2))
    misses = 0
    while len(kept) < target and misses < 20:
        candidates = _uniform_on_disk(rng, reach, 4 * (target - len(kept)))
        accepted = _sequential_accept(kept, candidates, diameter)[: target - len(kept)]
        misses = misses + 1 if len(accepted) == 0 else 0
        kept = np.vstack([kept, accepted])
    return np.column_stack([kept, np.full(len(kept), diameter / 2)])


def _uniform_on_disk(rng, radius, n):
    r = radius * np.sqrt(rng.random(n))
    phi = 2 * math.pi * rng.random(n)
    return np.column_stack([r * np.cos(phi), r * np.sin(phi)])


def _sequential_accept(kept, candidates, diameter):
    """The candidates that a sequential pass, in their order, keeps: each at least `diameter`
    from the kept centres and from the candidates kept before it."""
    if len(kept):
        far = cKDTree(kept).query(candidates, distance_upper_bound=diameter)[0] >= diameter
        candidates = candidates[far]
    if len(candidates) == 0:
        return candidates
    pairs = cKDTree(candidates).query_pairs(diameter, output_type="ndarray")
    rejected = np.zeros(len(candidates), dtype=bool)
    # A candidate is rejected when an earlier, kept candidate lies within a diameter of it.
    later_of = {}
    for i, j in pairs:
        later_of.setdefault(min(i, j), []).append(max(i, j))
    for i in range(len(candidates)):
        if not rejected[i]:
            rejected[later_of.get(i, [])] = True
    return candidates[~rejected]
