"""How a snapshot's beads fall onto a LIGGGHTS processors grid: each rank's own beads and its
ghosts.

LIGGGHTS 3.8 splits the box into px x py x pz equal bricks (`processors px py pz`; it has no
`balance`), and each rank also holds, as ghosts, the beads within the ghost cutoff of its brick
(bond_style chain/link raises it to two links, 11.5 mm, for 2 mm beads when angles exist and
newton_bond is off). A rank's work grows with its own beads and its ghosts; a step waits for the
busiest rank. These functions give both per rank from bead positions, and the grid of a given
rank count whose busiest rank holds the fewest beads.
"""
import itertools
from dataclasses import dataclass

import numpy as np
import pandas as pd


@dataclass(frozen=True)
class Grid:
    px: int
    py: int
    pz: int

    @classmethod
    def parse(cls, text: str) -> "Grid":
        """A grid written `PXxPYxPZ` (2x2x1)."""
        try:
            px, py, pz = (int(n) for n in text.lower().split("x"))
        except ValueError:
            raise ValueError(f"a processors grid is written PXxPYxPZ (e.g. 4x4x1), got {text!r}")
        if min(px, py, pz) < 1:
            raise ValueError(f"a processors grid needs at least 1 rank along each axis, got {text}")
        return cls(px, py, pz)

    @property
    def ranks(self) -> int:
        return self.px * self.py * self.pz

    def __str__(self) -> str:
        return f"{self.px}x{self.py}x{self.pz}"


def rank_loads(positions: np.ndarray, box: np.ndarray, grid: Grid, cutghost: float) -> pd.DataFrame:
    """Per rank of `grid` over `box` ((3, 2): lo, hi per axis, m), the beads it owns and its
    ghosts: the beads outside its brick but within `cutghost` (m) of it along every axis.
    One row per rank: i, j, k, n_local, n_ghost."""
    positions = np.asarray(positions, dtype=float)
    box = np.asarray(box, dtype=float)
    counts = np.array([grid.px, grid.py, grid.pz])
    edges = [np.linspace(box[a, 0], box[a, 1], counts[a] + 1) for a in range(3)]
    # the brick of each bead: LIGGGHTS puts a bead on a boundary into the upper brick
    cell = np.stack([np.clip(np.searchsorted(edges[a], positions[:, a], side="right") - 1,
                             0, counts[a] - 1) for a in range(3)], axis=1)
    rows = []
    for i, j, k in itertools.product(*(range(n) for n in counts)):
        index = (i, j, k)
        inside = np.ones(len(positions), dtype=bool)
        near = np.ones(len(positions), dtype=bool)
        for a in range(3):
            lo, hi = edges[a][index[a]], edges[a][index[a] + 1]
            inside &= cell[:, a] == index[a]
            near &= (positions[:, a] >= lo - cutghost) & (positions[:, a] <= hi + cutghost)
        rows.append({"i": i, "j": j, "k": k, "n_local": int(inside.sum()),
                     "n_ghost": int((near & ~inside).sum())})
    return pd.DataFrame(rows)


def grid_summary(positions, box, grid: Grid, cutghost: float) -> dict:
    """The busiest rank's share of `grid`: its beads over the mean (1 for an even split), its
    beads and ghosts, and how many ranks hold no bead."""
    loads = rank_loads(positions, box, grid, cutghost)
    mean = len(positions) / grid.ranks
    busiest = loads.loc[loads["n_local"].idxmax()]
    return {"grid": str(grid), "ranks": grid.ranks, "largest_local": int(busiest["n_local"]),
            "largest_over_mean": float(busiest["n_local"] / mean) if mean else None,
            "ghosts_of_largest": int(busiest["n_ghost"]),
            "largest_ghosts": int(loads["n_ghost"].max()),
            "idle_ranks": int((loads["n_local"] == 0).sum())}


def grids_of(ranks: int) -> list:
    """Every grid px x py x pz with px * py * pz = ranks and px == py (the heaps are round
    about the z axis: an x-y split other than square only unbalances them)."""
    grids = []
    for pz in range(1, ranks + 1):
        if ranks % pz:
            continue
        side = round((ranks // pz) ** 0.5)
        if side * side * pz == ranks:
            grids.append(Grid(side, side, pz))
    return grids


def best_grid(positions, box, ranks: int, cutghost: float) -> dict:
    """The grid of `ranks` ranks (grids_of) whose busiest rank owns the fewest beads, ties to
    the one with the fewer ghosts on it."""
    summaries = [grid_summary(positions, box, grid, cutghost) for grid in grids_of(ranks)]
    if not summaries:
        raise ValueError(f"{ranks} ranks make no grid n x n x m")
    return min(summaries, key=lambda s: (s["largest_local"], s["ghosts_of_largest"]))
