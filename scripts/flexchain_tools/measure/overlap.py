"""How deep the contacts of a heap press in: the overlap of each contact as a fraction of the
bead radius R, its largest and mean value at rest and while the heap forms.

The contacts counted are those that carry the heap's weight:
- two beads closer than the sum of their radii that are not linked (a link's two beads are held
  apart by the link, not by a contact; the links dump names them);
- a bead below the plate z = 0 of the lift and the funnel, or, on the pour's flat base, below the
  disk z = 0 inside its radius. The pour's rough base is a layer of fixed beads: its contacts
  are bead contacts.
The tube's, the funnel's and the hopper's walls are not counted: they hold few contacts and no
column's weight. The overlap of a pair is delta = R_i + R_j - |r_i - r_j|, over the mean of the
two radii; a bead's on the plate is R - z, over R.

The model's source chose its stiffness to keep the overlap below 0.1% of R (docs/physics.md).
"""
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np
from scipy.spatial import cKDTree

from flexchain_tools.core.errors import UserError
from flexchain_tools.measure.dump import read_links, read_snapshot
from flexchain_tools.measure.run_folder import RunFolder

# The phase of each protocol during which the heap forms (inputs/in.heap_<protocol>).
FORMING_PHASE = {"lift": "lift", "funnel": "funnel", "pour": "pour"}


@dataclass
class OverlapStats:
    """The overlaps of a set of snapshots, as fractions of R: the largest and the mean over
    every contact of every snapshot."""
    max_over_R: Optional[float]
    mean_over_R: Optional[float]
    n_contacts: int
    n_snapshots: int

    @classmethod
    def of(cls, overlaps: list) -> "OverlapStats":
        values = np.concatenate(overlaps) if overlaps else np.empty(0)
        if values.size == 0:
            return cls(None, None, 0, len(overlaps))
        return cls(float(values.max()), float(values.mean()), int(values.size), len(overlaps))


def contact_overlaps(atoms, linked_pairs, plate_radius=None) -> np.ndarray:
    """The overlap over R of every contact of one snapshot (module doc): `atoms` with x y z
    radius, indexed by id; `linked_pairs` an (n, 2) array of the linked beads' ids;
    `plate_radius` the plate's radius (m), np.inf for a plate without edge, None for no plate."""
    positions = atoms[["x", "y", "z"]].to_numpy()
    radii = atoms["radius"].to_numpy()
    tree = cKDTree(positions)
    pairs = tree.query_pairs(2 * radii.max(), output_type="ndarray")
    i, j = pairs[:, 0], pairs[:, 1]
    delta = radii[i] + radii[j] - np.linalg.norm(positions[i] - positions[j], axis=1)
    touching = delta > 0
    i, j, delta = i[touching], j[touching], delta[touching]
    if len(linked_pairs):
        ids = atoms.index.to_numpy(dtype=np.int64)
        keep = ~np.isin(_pair_keys(ids[i], ids[j]),
                        _pair_keys(*np.asarray(linked_pairs, dtype=np.int64).T))
        i, j, delta = i[keep], j[keep], delta[keep]
    overlaps = [delta / (0.5 * (radii[i] + radii[j]))]
    if plate_radius is not None:
        on_plate = ((positions[:, 2] < radii)
                    & (np.hypot(positions[:, 0], positions[:, 1]) <= plate_radius))
        overlaps.append((radii - positions[:, 2])[on_plate] / radii[on_plate])
    return np.concatenate(overlaps)


def _pair_keys(a, b) -> np.ndarray:
    """One integer per unordered pair of atom ids."""
    low, high = np.minimum(a, b), np.maximum(a, b)
    return low * (1 << 32) + high


def snapshot_overlaps(dump: Path, links: Path, plate_radius) -> np.ndarray:
    """contact_overlaps of the last snapshot of `dump`, with the links of `links`."""
    atoms = read_snapshot(dump, require=("id", "x", "y", "z", "radius")).atoms
    link_table = read_links(links)
    link_table.require_ids("telling linked beads from touching ones")
    return contact_overlaps(atoms, link_table.links[["batom1", "batom2"]].to_numpy(),
                            plate_radius)


def plate_radius_of(protocol, base, disk_radius) -> Optional[float]:
    """The radius of the plate at z = 0 that the heap rests on: no edge for the lift's and the
    funnel's plate, the disk's (`disk_radius`, m) on the pour's flat base, and none on its rough
    base (its fixed beads are the base)."""
    if protocol != "pour":
        return np.inf
    return disk_radius if base == "flat" else None


def run_overlaps(run_dir, plate_radius) -> dict:
    """The overlaps of a heap's run folder: at rest (final.dump) and while the heap forms (every
    periodic dump of the protocol's forming phase: the lift, the funnel's or the pour's flow),
    with the plate of `plate_radius` (plate_radius_of).
    Returns {"at_rest": OverlapStats, "forming": OverlapStats, "phase": name}."""
    run = RunFolder.open(run_dir)
    final = run.path / "final.dump"
    if not final.is_file():
        raise UserError(f"{final} does not exist: the run has not finished")
    at_rest = OverlapStats.of([snapshot_overlaps(final, run.path / "final.links.dump",
                                                 plate_radius)])
    phase = FORMING_PHASE[run.protocol]
    phases = run.phases().set_index("phase")
    if phase not in phases.index:
        raise UserError(f"the logs of {run.path} do not mark the {phase} phase: the run's deck "
                        "is not of this version")
    first, last = phases.loc[phase, ["start_step", "end_step"]]
    forming = [snapshot_overlaps(run.dump_path(step), run.links_path(step), plate_radius)
               for step in run.steps() if first <= step <= last]
    return {"at_rest": at_rest, "forming": OverlapStats.of(forming), "phase": phase}


def overlap_outputs(run_dir, plate_radius) -> dict:
    """run_overlaps as the flat fields of a heap's summary outputs (fractions of R)."""
    found = run_overlaps(run_dir, plate_radius)
    rest, forming = found["at_rest"], found["forming"]
    return {"max_overlap_at_rest": rest.max_over_R, "mean_overlap_at_rest": rest.mean_over_R,
            "max_overlap_forming": forming.max_over_R,
            "mean_overlap_forming": forming.mean_over_R,
            "overlap_forming_phase": found["phase"],
            "overlap_forming_snapshots": forming.n_snapshots}


def describe_overlaps(outputs) -> str:
    """One line of overlap_outputs' fields, for the terminal."""
    def figure(name):
        value = outputs.get(name)
        return "-" if value is None else f"{value:.1e}"
    return (f"contact overlap over R: at rest largest {figure('max_overlap_at_rest')}, mean "
            f"{figure('mean_overlap_at_rest')}; during the {outputs['overlap_forming_phase']} "
            f"({outputs['overlap_forming_snapshots']} snapshots) largest "
            f"{figure('max_overlap_forming')}, mean {figure('mean_overlap_forming')}")
