"""Synthetic heaps for the repose tests: random bead centres filling a known shape."""
import math

import numpy as np
import pandas as pd

DIAMETER = 2e-3
# Bead centres per m^3 of a random packing of volume fraction 0.6
NUMBER_DENSITY = 0.6 / (math.pi * DIAMETER**3 / 6)


def _frame(points, rng):
    n = len(points)
    return pd.DataFrame({"mol": rng.integers(1, max(n // 12, 1) + 1, n), "type": 1,
                         "x": points[:, 0], "y": points[:, 1], "z": points[:, 2],
                         "radius": DIAMETER / 2}, index=pd.RangeIndex(1, n + 1, name="id"))


def _uniform_cylinder(rng, radius, height, z0=0.0):
    n = rng.poisson(NUMBER_DENSITY * math.pi * radius**2 * height)
    r = radius * np.sqrt(rng.random(n))
    phi = rng.random(n) * 2 * math.pi
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z0 + rng.random(n) * height])


def cone(angle_deg, base_radius, roughness=DIAMETER, centre=(0.0, 0.0), seed=0):
    """Random centres filling a cone of slope `angle_deg` and `base_radius` on z = 0 (centres at
    least one radius above the floor). The surface is loose: each centre is kept if it lies below
    the cone surface lowered by a uniform random depth in [0, roughness]."""
    return frustum(angle_deg, base_radius, 0.0, roughness, centre, seed)


def frustum(angle_deg, base_radius, top_radius, roughness=DIAMETER, centre=(0.0, 0.0), seed=0):
    """As cone, cut flat at the height where its flank is `top_radius` from the axis: the shape
    of a slumped column whose top did not move."""
    rng = np.random.default_rng(seed)
    slope = math.tan(math.radians(angle_deg))
    height = (base_radius - top_radius) * slope
    points = _uniform_cylinder(rng, base_radius, height)
    r = np.hypot(points[:, 0], points[:, 1])
    surface = np.minimum((base_radius - r) * slope, height) - roughness * rng.random(len(points))
    points = points[(points[:, 2] <= surface)]
    points[:, 2] += DIAMETER / 2
    points[:, :2] += centre
    return _frame(points, rng)


def annulus_layer(inner_radius, outer_radius, layers, seed=0):
    """Random centres of a flat ring `layers` beads thick on z = 0, between the radii: the toe
    layer that spreads around a cone."""
    rng = np.random.default_rng(seed)
    area = math.pi * (outer_radius**2 - inner_radius**2)
    n = rng.poisson(NUMBER_DENSITY * area * layers * DIAMETER)
    r = np.sqrt(inner_radius**2 + (outer_radius**2 - inner_radius**2) * rng.random(n))
    phi = rng.random(n) * 2 * math.pi
    z = DIAMETER / 2 + (layers - 1) * DIAMETER * rng.random(n)
    return _frame(np.column_stack([r * np.cos(phi), r * np.sin(phi), z]), rng)


def with_toe_layer(frame, outer_radius, layers, seed=0):
    """`frame` (a heap around the axis) with a toe layer `layers` beads thick from its edge out to
    `outer_radius` (ids renumbered)."""
    r = np.hypot(frame["x"], frame["y"]).max()
    toe = annulus_layer(r, outer_radius, layers, seed)
    joined = pd.concat([frame, toe], ignore_index=True)
    joined.index = pd.RangeIndex(1, len(joined) + 1, name="id")
    return joined


def cut_at_edge(frame, disk_radius):
    """The beads of `frame` whose centres lie on a disk of `disk_radius` about the axis: a heap
    whose flanks the base's edge cut off (the rest fell over it)."""
    return frame[np.hypot(frame["x"], frame["y"]) <= disk_radius - DIAMETER / 2]


def cylinder_fill(radius, height, seed=0):
    """Random centres filling an upright cylinder: a flat layer (wide) or a column (tall)."""
    rng = np.random.default_rng(seed)
    points = _uniform_cylinder(rng, radius, height, z0=DIAMETER / 2)
    return _frame(points, rng)


DUMP_COLUMNS = ["id", "mol", "type", "x", "y", "z", "vx", "vy", "vz", "radius", "fx", "fy", "fz"]


def dump_text(frames, columns=DUMP_COLUMNS, box=((-0.1, 0.1), (-0.1, 0.1), (0.0, 0.2))):
    """A LIGGGHTS `dump custom` text of {step: frame} (frames indexed by id; absent columns 0)."""
    parts = []
    for step, frame in frames.items():
        table = frame.reset_index().reindex(columns=columns, fill_value=0.0)
        parts.append(f"ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ATOMS\n{len(table)}\n"
                     "ITEM: BOX BOUNDS ff ff ff\n"
                     + "".join(f"{lo:g} {hi:g}\n" for lo, hi in box)
                     + f"ITEM: ATOMS {' '.join(columns)}\n"
                     + table.to_csv(sep=" ", header=False, index=False))
    return "".join(parts)
