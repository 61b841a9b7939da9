"""Independent references for the chain statistics: brute force over all bead pairs, the
topology from the data file (not the links dump), angles by arccos, loops over chains."""
import math
from pathlib import Path

import numpy as np
import pandas as pd


def data_topology(path):
    """(bonds, angles) of a LIGGGHTS data file: atom-id pairs and triples."""
    sections, current = {"Bonds": [], "Angles": []}, None
    for line in Path(path).read_text().splitlines():
        words = line.split("#")[0].split()
        if not words:
            continue
        if words[0] in ("Atoms", "Velocities", "Bonds", "Angles") or words[0].endswith("Coeffs"):
            current = words[0]
            continue
        if current in sections:
            sections[current].append([int(w) for w in words[2:]])
    return (np.array(sections["Bonds"], dtype=int).reshape(-1, 2),
            np.array(sections["Angles"], dtype=int).reshape(-1, 3))


def coordination(atoms, bonds):
    """Per bead (in atoms' order): z_links, z_nc_same_chain, z_nc_other_chain, from every pair."""
    ids = atoms.index.to_numpy()
    xyz = atoms[["x", "y", "z"]].to_numpy()
    radius = atoms["radius"].to_numpy()
    mol = atoms["mol"].to_numpy()
    linked = {frozenset(map(int, pair)) for pair in bonds}
    row = {int(i): k for k, i in enumerate(ids)}
    z_links = np.zeros(len(ids), int)
    for a, b in bonds:
        z_links[row[a]] += 1
        z_links[row[b]] += 1
    same, other = np.zeros(len(ids), int), np.zeros(len(ids), int)
    distance = np.sqrt(((xyz[:, None, :] - xyz[None, :, :]) ** 2).sum(axis=2))
    touching = distance < radius[:, None] + radius[None, :]
    for i, j in zip(*np.nonzero(np.triu(touching, k=1))):
        if frozenset((int(ids[i]), int(ids[j]))) in linked:
            continue
        target = same if mol[i] == mol[j] else other
        target[i] += 1
        target[j] += 1
    return z_links, same, other


def flex_angles(atoms, angles):
    """The angle (deg) at the middle bead of each (i, j, k), by arccos of the dot product."""
    xyz = atoms[["x", "y", "z"]]
    result = []
    for i, j, k in angles:
        a = xyz.loc[i].to_numpy() - xyz.loc[j].to_numpy()
        b = xyz.loc[k].to_numpy() - xyz.loc[j].to_numpy()
        cosine = a @ b / (np.linalg.norm(a) * np.linalg.norm(b))
        result.append(math.degrees(math.acos(max(-1.0, min(1.0, cosine)))))
    return np.array(result)


def link_gaps(atoms, bonds):
    xyz = atoms[["x", "y", "z"]]
    return np.array([np.linalg.norm(xyz.loc[a].to_numpy() - xyz.loc[b].to_numpy())
                     - atoms.at[a, "radius"] - atoms.at[b, "radius"] for a, b in bonds])


def chain_shapes(atoms, bonds):
    """Per molecule: end-to-end distance (between its beads with one link) and radius of
    gyration, by a loop over the chains."""
    degree = pd.Series(0, index=atoms.index)
    for a, b in bonds:
        degree[a] += 1
        degree[b] += 1
    rows = []
    for mol, beads in atoms.groupby("mol"):
        xyz = beads[["x", "y", "z"]].to_numpy()
        ends = beads.index[degree[beads.index] == 1]
        if len(beads) == 1:
            end_to_end = 0.0
        else:
            assert len(ends) == 2
            end_to_end = np.linalg.norm(atoms.loc[ends[0], ["x", "y", "z"]].to_numpy()
                                        - atoms.loc[ends[1], ["x", "y", "z"]].to_numpy())
        centre = xyz.mean(axis=0)
        gyration = math.sqrt(sum(np.sum((p - centre) ** 2) for p in xyz) / len(xyz))
        rows.append((mol, end_to_end, gyration))
    return pd.DataFrame(rows, columns=["mol", "end_to_end_m", "radius_of_gyration_m"])


def lattice_cone(kind, diameter, base_radius, angle_deg, seed):
    """Bead centres of a simple cubic ("sc", packing pi/6) or face-centred cubic ("fcc", packing
    pi/(3 sqrt 2)) lattice of touching beads, randomly rotated, cut to a cone on z = 0."""
    rng = np.random.default_rng(seed)
    if kind == "sc":
        cell, basis = diameter, np.zeros((1, 3))
    else:
        cell = diameter * math.sqrt(2)
        basis = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
    height = base_radius * math.tan(math.radians(angle_deg))
    n = int(math.ceil(1.8 * max(base_radius, height) / cell))
    grid = np.stack(np.meshgrid(*[np.arange(-n, n + 1)] * 3, indexing="ij"), -1).reshape(-1, 3)
    points = ((grid[:, None, :] + basis[None]) * cell).reshape(-1, 3)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    points = points @ q.T + rng.random(3) * cell
    points[:, 2] += height / 2
    r = np.hypot(points[:, 0], points[:, 1])
    z = points[:, 2]
    keep = (z >= diameter / 2) & (z - diameter / 2 <= (base_radius - r) * math.tan(
        math.radians(angle_deg)))
    points = points[keep]
    return pd.DataFrame({"mol": np.arange(1, len(points) + 1), "type": 1, "x": points[:, 0],
                         "y": points[:, 1], "z": points[:, 2], "radius": diameter / 2},
                        index=pd.RangeIndex(1, len(points) + 1, name="id"))
