"""The identity of the measurement that turns a heap's final.dump into a row: a hash over the
thresholds of HeapCriteria and what measure_heap makes of a few reference heaps.

The reference heaps are synthetic and fixed (a seeded cone, a slumped column with a flat top, a
standing column, and the cone on a finite disk with beads lost over its edge), so a refactor that
measures the same (a renamed function, a moved module, a comment) keeps the identity, while a
change to a threshold or to what the measurement computes changes it. Numbers enter the hash
rounded to DIGITS significant digits: a change in the order of a sum does not count.
"""
import functools
import hashlib
import json
from dataclasses import asdict

import numpy as np
import pandas as pd

from flexchain_tools.measure.repose import HeapCriteria, measure_heap

DIGITS = 9
IDENTITY_DIGITS = 16
BEAD = 1e-3          # m, the reference beads' radius


def _heap(surface, n_beads, radius_out, seed) -> pd.DataFrame:
    """n_beads beads spread uniformly under the surface z(r) out to radius_out (m)."""
    rng = np.random.default_rng(seed)
    r = radius_out * np.sqrt(rng.random(4 * n_beads))
    z = rng.random(4 * n_beads) * surface(0.0)
    keep = z <= surface(r)
    r, z = r[keep][:n_beads], z[keep][:n_beads]
    phi = rng.random(len(r)) * 2 * np.pi
    return pd.DataFrame({"x": r * np.cos(phi), "y": r * np.sin(phi), "z": z + BEAD,
                         "radius": BEAD})


def reference_heaps() -> dict:
    """The reference heaps by name: (frame, the keywords of measure_heap)."""
    cone = _heap(lambda r: np.maximum(0.0, 0.03 - 0.75 * np.asarray(r)), 3000, 0.04, 1)
    flat_top = _heap(lambda r: np.clip(0.03 - 1.5 * (np.asarray(r) - 0.012), 0.0, 0.02),
                     3000, 0.035, 2)
    column = _heap(lambda r: np.where(np.asarray(r) <= 0.008, 0.06, 0.0), 1500, 0.008, 3)
    return {"cone": (cone, {"base_z": 0.0}),
            "flat top": (flat_top, {"base_z": 0.0}),
            "column": (column, {"base_z": 0.0, "settled_height": 0.062}),
            "cone on a disk": (cone, {"base_z": 0.0, "disk_radius": 0.041, "n_lost": 40})}


def _rounded(value):
    if isinstance(value, float):
        return float(f"{value:.{DIGITS}g}")
    if isinstance(value, dict):
        return {k: _rounded(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_rounded(v) for v in value]
    return value


@functools.lru_cache(maxsize=None)
def measure_identity() -> str:
    """16 hex digits of the SHA-256 over HeapCriteria's defaults and the rounded results of
    measure_heap on reference_heaps()."""
    criteria = HeapCriteria()
    record = {"criteria": asdict(criteria)}
    for name, (frame, keywords) in reference_heaps().items():
        result = measure_heap(frame, criteria=criteria, **keywords)
        record[name] = {**result.to_dict(),
                        "profile": result.profile.round(12).to_dict(orient="list")}
    text = json.dumps(_rounded(record), sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:IDENTITY_DIGITS]
