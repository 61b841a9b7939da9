"""Chain-aware statistics of one snapshot: coordination, links, flex angles, core packing, chains.

Inputs are the beads of a dump (DataFrame indexed by atom id with mol x y z radius) and the links
of the same step with their bead ids (dump.read_links). Everything is vectorised over beads,
links and contacts (numpy, pandas, scipy); docs/analysis.md defines each quantity.

- Contacts: scipy's cKDTree lists the bead pairs closer than twice the largest radius; a pair
  touches when its centre distance is below r_i + r_j, the criterion of LIGGGHTS's granular pair
  style. Linked pairs never form a frictional contact (special_bonds lj/coul 0 1 1), so touching
  pairs that are linked are left out of Z_nc; the links come from the links dump.
- Links: gap g = dist - r_1 - r_2; touching g <= 0, slack 0 < g < l0, taut g >= l0; the tension
  is the link force pulling the beads together (the negative of bond/local's force).
- Flex angles: at every bead with exactly two links, the angle between them (180 deg straight);
  at the stop when it is at most theta0 + stop_tolerance_deg.
- Core packing fraction: the bead volume whose centres lie in the core cylinder over its volume.
"""
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.spatial import cKDTree

from flexchain_tools.core.errors import UserError
from flexchain_tools.measure.repose import measure_heap

# An angle pressed against the stop sits below theta0 by the penalty's give, df / k_theta (a
# load of 100 bead weights, 0.032 N, against k_theta = 10 N/rad: 0.18 deg). Angles just lifted
# off the stop pile up above it: in the quick heap the density of angles over theta0 falls to
# that of the free angles within 0.1 to 0.5 deg (docs/analysis.md), so those count too.
STOP_TOLERANCE_DEG = 0.5
BEAD_COLUMNS = ("mol", "x", "y", "z", "radius")


@dataclass
class SnapshotStatistics:
    step: int
    summary: dict            # one row of analysis.csv
    beads: pd.DataFrame      # per bead: mol, z_links, z_nc_same_chain, z_nc_other_chain, z
    links: pd.DataFrame      # per link: beads, chain, gap, state, tension, midpoint
    angles: pd.DataFrame     # per vertex bead: its id, chain, flex angle, at_stop
    chains: pd.DataFrame     # per chain: beads, end-to-end distance, radius of gyration
    heap: object             # the repose.HeapMeasurement the core is defined from


def snapshot_statistics(atoms, links, l0, theta0_deg, step=0, base_z=0.0,
                        stop_tolerance_deg=STOP_TOLERANCE_DEG, heap_min_z=None):
    """The statistics of one snapshot. `links` is a LinkSnapshot with bead ids; `l0` (m) and
    `theta0_deg` are the run's link and flex-angle parameters; `base_z` the floor (m);
    `heap_min_z` keeps only beads above it for the heap (the pour's disk, not its catch plane)."""
    missing = [name for name in BEAD_COLUMNS if name not in atoms.columns]
    if missing:
        raise UserError(f"step {step}: the beads lack the column(s) {', '.join(missing)} "
                        f"(needed: id {' '.join(BEAD_COLUMNS)})")
    links.require_ids()
    positions = atoms[["x", "y", "z"]].to_numpy(float)
    radii = atoms["radius"].to_numpy(float)
    mol = atoms["mol"].to_numpy(np.int64)
    n = len(atoms)

    first, second = _bead_rows(atoms, links)
    z_links = np.bincount(np.r_[first, second], minlength=n)
    contact_i, contact_j = _touching_pairs(positions, radii)
    linked = np.isin(_pair_keys(contact_i, contact_j, n), _pair_keys(first, second, n))
    contact_i, contact_j = contact_i[~linked], contact_j[~linked]
    same = mol[contact_i] == mol[contact_j]
    z_same = np.bincount(np.r_[contact_i[same], contact_j[same]], minlength=n)
    z_other = np.bincount(np.r_[contact_i[~same], contact_j[~same]], minlength=n)
    beads = pd.DataFrame({"mol": mol, "z_links": z_links, "z_nc_same_chain": z_same,
                          "z_nc_other_chain": z_other}, index=atoms.index)
    beads["z_nc"] = z_same + z_other
    beads["z"] = beads["z_nc"] + z_links

    per_link = _link_table(links.links, first, second, positions, radii, mol, l0)
    angles = _flex_angles(first, second, positions, atoms.index.to_numpy(), mol, theta0_deg,
                          stop_tolerance_deg)
    chains = _chain_table(atoms, z_links)
    heap_beads = atoms if heap_min_z is None else atoms[atoms["z"] > heap_min_z]
    heap = measure_heap(heap_beads, base_z=base_z)
    core = core_packing(heap_beads, heap)

    n_links = len(per_link)

    def share(mask):
        return float(mask.mean()) if len(mask) else np.nan

    summary = {
        "step": step, "n_beads": n, "n_links": n_links, "n_contacts": int(len(contact_i)),
        "z_mean": float(beads["z"].mean()), "z_nc_mean": float(beads["z_nc"].mean()),
        "z_nc_same_chain_mean": float(z_same.mean()),
        "z_nc_other_chain_mean": float(z_other.mean()),
        "z_links_mean": float(z_links.mean()),
        "taut_fraction": share(per_link["state"] == "taut"),
        "slack_fraction": share(per_link["state"] == "slack"),
        "touching_fraction": share(per_link["state"] == "touching"),
        "tension_mean_n": float(per_link["tension_n"].mean()) if n_links else np.nan,
        "tension_max_n": float(per_link["tension_n"].max()) if n_links else np.nan,
        "n_angles": int(len(angles)),
        "at_stop_fraction": share(angles["at_stop"]),
        "flex_angle_mean_deg": float(angles["theta_deg"].mean()) if len(angles) else np.nan,
        **core,
        "heap_regime": heap.regime, "angle_of_repose_deg": heap.angle_deg,
        "heap_height_m": heap.height_m,
        "end_to_end_mean_m": float(chains["end_to_end_m"].mean()),
        "radius_of_gyration_mean_m": float(chains["radius_of_gyration_m"].mean()),
    }
    return SnapshotStatistics(step, summary, beads, per_link, angles, chains, heap)


def link_table(atoms, links, l0) -> pd.DataFrame:
    """The links of a LinkSnapshot attributed to the beads of the same step: batom1 batom2
    btype mol dist_m gap_m state (touching, slack, taut) tension_n eng_j and the midpoint
    x_m y_m z_m. `l0` (m) is the links' free elongation."""
    links.require_ids()
    first, second = _bead_rows(atoms, links)
    return _link_table(links.links, first, second, atoms[["x", "y", "z"]].to_numpy(float),
                       atoms["radius"].to_numpy(float), atoms["mol"].to_numpy(np.int64), l0)


def _bead_rows(atoms, links):
    """The rows in `atoms` of each link's two beads."""
    first = atoms.index.get_indexer(links.links["batom1"].to_numpy())
    second = atoms.index.get_indexer(links.links["batom2"].to_numpy())
    if (first < 0).any() or (second < 0).any():
        unknown = links.links.loc[(first < 0) | (second < 0), ["batom1", "batom2"]].iloc[0]
        raise UserError(f"{links.path}: the link {unknown['batom1']}-{unknown['batom2']} names "
                        f"a bead that the bead dump of step {links.step} does not hold")
    return first, second


def _touching_pairs(positions, radii):
    """The bead index pairs (i < j) whose centre distance is below r_i + r_j."""
    pairs = cKDTree(positions).query_pairs(2 * radii.max(), output_type="ndarray")
    i, j = pairs[:, 0], pairs[:, 1]
    distance = np.linalg.norm(positions[i] - positions[j], axis=1)
    touching = distance < radii[i] + radii[j]
    return i[touching], j[touching]


def _pair_keys(i, j, n):
    """One integer per unordered pair of bead indices."""
    return np.minimum(i, j).astype(np.int64) * n + np.maximum(i, j)


def _link_table(links, first, second, positions, radii, mol, l0):
    gap = links["dist"].to_numpy(float) - radii[first] - radii[second]
    state = np.where(gap <= 0, "touching", np.where(gap < l0, "slack", "taut"))
    midpoint = 0.5 * (positions[first] + positions[second])
    return pd.DataFrame({
        "batom1": links["batom1"].to_numpy(), "batom2": links["batom2"].to_numpy(),
        "btype": links["btype"].to_numpy(), "mol": mol[first],
        "dist_m": links["dist"].to_numpy(float), "gap_m": gap, "state": state,
        "tension_n": -links["force"].to_numpy(float), "eng_j": links["eng"].to_numpy(float),
        "x_m": midpoint[:, 0], "y_m": midpoint[:, 1], "z_m": midpoint[:, 2]})


def _flex_angles(first, second, positions, ids, mol, theta0_deg, stop_tolerance_deg):
    """The angle between the two links at each bead that has exactly two."""
    ends = np.r_[first, second]
    others = np.r_[second, first]
    order = np.argsort(ends, kind="stable")
    ends, others = ends[order], others[order]
    counts = np.bincount(ends, minlength=len(positions))
    vertex = np.flatnonzero(counts == 2)
    start = np.searchsorted(ends, vertex)
    a = positions[others[start]] - positions[vertex]
    b = positions[others[start + 1]] - positions[vertex]
    theta = np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b), axis=1),
                                  np.einsum("ij,ij->i", a, b)))
    return pd.DataFrame({"id": ids[vertex], "mol": mol[vertex], "theta_deg": theta,
                         "at_stop": theta <= theta0_deg + stop_tolerance_deg})


def _chain_table(atoms, z_links):
    """Per chain (molecule): beads, end-to-end distance between its two one-link beads (0 for a
    free bead, NaN for a chain without exactly two ends) and radius of gyration."""
    xyz = atoms[["x", "y", "z"]]
    groups = xyz.groupby(atoms["mol"].to_numpy(np.int64))
    spread = ((xyz - groups.transform("mean")) ** 2).sum(axis=1)
    chains = pd.DataFrame({
        "n_beads": groups.size(),
        "radius_of_gyration_m": np.sqrt(spread.groupby(atoms["mol"].to_numpy(np.int64)).mean()),
        "z_centre_m": groups["z"].mean()})
    ends = xyz[z_links == 1]
    by_chain = ends.groupby(atoms["mol"].to_numpy(np.int64)[z_links == 1])
    two = by_chain.size() == 2
    first, last = by_chain.first()[two], by_chain.last()[two]
    chains["end_to_end_m"] = np.sqrt(((first - last) ** 2).sum(axis=1))
    chains.loc[chains["n_beads"] == 1, "end_to_end_m"] = 0.0
    chains.index.name = "mol"
    return chains.reset_index()[["mol", "n_beads", "end_to_end_m", "radius_of_gyration_m",
                                 "z_centre_m"]]


def core_packing(atoms, heap) -> dict:
    """The packing fraction in the heap's core: the cylinder around the heap axis of radius R/2
    from one bead diameter above the base up to half the heap height H, where R is the fitted
    base radius (for a pile that is no heap, e.g. the column in the tube, the mean radius at
    which its surface comes down to the toe). A cone of any angle contains this cylinder. The
    bead volume counted is that of the beads whose centres lie inside."""
    if heap.base_radius_m is not None:
        outer = heap.base_radius_m
    else:
        outer = float(heap.sectors["footprint_m"].mean())
    radius = 0.5 * outer
    bottom, top = heap.base_z + heap.diameter, heap.base_z + 0.5 * heap.height_m
    result = {"core_packing_fraction": np.nan, "core_radius_m": radius,
              "core_bottom_m": bottom, "core_top_m": top, "core_beads": 0}
    if not (radius > 0 and top > bottom):
        return result
    r = np.hypot(atoms["x"].to_numpy(float) - heap.centre[0],
                 atoms["y"].to_numpy(float) - heap.centre[1])
    z = atoms["z"].to_numpy(float)
    inside = (r < radius) & (z >= bottom) & (z < top)
    volume = np.pi * radius**2 * (top - bottom)
    bead_volume = 4.0 / 3.0 * np.pi * (atoms["radius"].to_numpy(float)[inside] ** 3).sum()
    result.update(core_packing_fraction=float(bead_volume / volume),
                  core_beads=int(inside.sum()))
    return result
