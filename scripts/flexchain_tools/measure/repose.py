"""The angle of repose of a heap of beads, from one snapshot (a DataFrame with x, y, z, radius).

1. Surface. The floor is cut into square columns two bead diameters wide; the highest bead top
   (z + radius, above the base) of each column is a surface point. Around the heap axis the
   surface points are split into `n_sectors` equal azimuthal sectors and, in each, into radial
   bins one bead diameter wide; a bin's surface is the mean of its points.
2. Flank. In each sector the flank is the run of bins outward of the top cap (the last bin whose
   surface is at or above `cap_fraction` of the heap height) up to the toe (the first bin below
   `toe_fraction` of the height, or an empty bin). A least-squares line z = a + b r through these
   bins gives the sector's angle atan(-b) and its base radius, where the line comes down to half a
   bead diameter above the base (the bead tops of a heap's edge lie one diameter up, its centres
   half a diameter).
3. Flank slope: the mean over the sectors with a fit, with their standard deviation, once at
   least half of the sectors have one.
4. Regime. The shape is classified (classify_regime) as a `pile` (a cone: the angle of repose),
   `partial` (a slumped column or frustum with a wide flat top: its flank slope is reported but it
   is not an angle of repose), `column` (still standing), `layer` (flat and low) or `edge` (held
   by the base's edge, or lost beads over it), from the plateau ratio, the slenderness, the fitted
   sectors, when the settled column's height is known the height ratio, and when the base's
   radius is known the footprint's reach and the beads lost over the edge. Only a pile's flank
   slope is an angle of repose. The thresholds are HeapCriteria's; docs/repose.md says how each
   was chosen.
"""
import math
from dataclasses import dataclass, field
from typing import Optional

import numpy as np
import pandas as pd

PILE, PARTIAL, COLUMN, LAYER, EDGE = "pile", "partial", "column", "layer", "edge"
REGIMES = (PILE, PARTIAL, COLUMN, LAYER, EDGE)


@dataclass(frozen=True)
class HeapCriteria:
    """Parameters of the measurement; the defaults are the documented ones (docs/repose.md,
    "Regimes", gives the shapes each threshold was chosen from)."""
    n_sectors: int = 8
    bin_width: Optional[float] = None       # m; default: one bead diameter
    column_width: Optional[float] = None    # m; default: two bead diameters
    cap_fraction: float = 0.8               # the top cap: surface above 80 % of the height
    toe_fraction: float = 0.2               # the toe: surface below 20 % of the height
    min_flank_bins: int = 3                 # a sector's flank needs this many bins for a fit
    # --- regime thresholds ---
    min_beads: int = 50                     # fewer: a layer (nothing to measure)
    min_height_diameters: float = 5.0       # lower: a layer (a spread of free beads measured
                                            # 3.4, the lowest pile measured 7.6)
    max_pile_plateau: float = 0.45          # wider flat top: not a cone (cones 0.12-0.38,
                                            # a slumped column 0.52)
    min_flat_top_plateau: float = 0.6       # a column's or a layer's flat top (slumped 0.52,
                                            # standing 0.66)
    max_angle_deg: float = 80.0             # steeper flanks: a column's walls
    min_standing_height_ratio: float = 0.9  # a column kept at least this share of its height
                                            # (a slumped column kept 0.77)
    min_column_slenderness: float = 0.5     # height / footprint radius: a flat top lower than
                                            # this is a layer
    # --- the base's edge (when the base's radius is known) ---
    max_lost_fraction: float = 0.01         # more beads lost over the edge: held by the edge
    min_edge_clearance_diameters: float = 2.0   # a footprint closer to the edge (one surface
                                            # column) reaches it
    fixed_base: bool = False                # the method measures a heap held by its base's
                                            # edge (a fixed-base heap): no edge regime


@dataclass(frozen=True)
class ShapeFeatures:
    """The numbers that decide the regime of a measured shape."""
    n_beads: int
    height_diameters: float                 # the height in bead diameters
    plateau_ratio: Optional[float]          # mean cap radius / mean footprint radius
    slenderness: Optional[float]            # height / mean footprint radius
    n_sectors: int
    n_sectors_fitted: int
    flank_slope_deg: Optional[float]        # mean over the fitted sectors
    height_ratio: Optional[float] = None    # height / settled column height, if known
    edge_clearance_diameters: Optional[float] = None   # from the footprint to the base's edge
    lost_fraction: Optional[float] = None   # beads lost over the base's edge / all beads


def classify_regime(f: ShapeFeatures, c: HeapCriteria = HeapCriteria()) -> tuple:
    """(regime, reason) of a shape: PILE with reason "", or another regime and why.

    A shape without a flank (walls or a step) or with a flat top is a column if it kept its
    settled height, a layer if it is low and wide, else a slumped column (partial). Without the
    settled height, only walls make a column: a flat top with sloping flanks may be a standing
    column or a slumped one, and is reported as partial."""
    if f.n_beads < c.min_beads:
        return LAYER, f"too few beads for a heap ({f.n_beads} < {c.min_beads})"
    if f.height_diameters < c.min_height_diameters:
        return LAYER, (f"flat layer: {f.height_diameters:.1f} bead diameters high, below "
                       f"{c.min_height_diameters:g}")
    if not c.fixed_base:
        if f.lost_fraction is not None and f.lost_fraction > c.max_lost_fraction:
            return EDGE, (f"held by the base's edge: {100 * f.lost_fraction:.1f}% of the beads "
                          f"fell over it (more than {100 * c.max_lost_fraction:g}%)")
        if (f.edge_clearance_diameters is not None
                and f.edge_clearance_diameters < c.min_edge_clearance_diameters):
            return EDGE, (f"held by the base's edge: its footprint comes within "
                          f"{f.edge_clearance_diameters:.1f} bead diameters of it (less than "
                          f"{c.min_edge_clearance_diameters:g})")
    if f.n_sectors_fitted < math.ceil(f.n_sectors / 2):
        flank, edge = False, (f"no flank: only {f.n_sectors_fitted} of {f.n_sectors} sectors "
                              f"have a falling flank of at least {c.min_flank_bins} bins")
    elif f.flank_slope_deg > c.max_angle_deg:
        flank, edge = False, (f"walls: the flank is {f.flank_slope_deg:.0f} deg steep, above "
                              f"{c.max_angle_deg:g}")
    else:
        flank, edge = True, ""
    flat_top = f.plateau_ratio is not None and f.plateau_ratio >= c.min_flat_top_plateau
    if flat_top:
        top = (f"its flat top spans {f.plateau_ratio:.2f} of its footprint radius (at least "
               f"{c.min_flat_top_plateau:g})")
        edge = f"{edge}; {top}" if edge else top
    if not flank or flat_top:
        kept = None if f.height_ratio is None else f.height_ratio >= c.min_standing_height_ratio
        slender = f.slenderness is not None and f.slenderness >= c.min_column_slenderness
        if f.height_ratio is not None:
            edge += (f"; it stands {f.height_ratio:.2f} of its settled height high ("
                     f"{'at least' if kept else 'below'} {c.min_standing_height_ratio:g})")
        if kept or (kept is None and not flank and slender):
            return COLUMN, f"standing column: {edge}"
        if slender:
            return PARTIAL, f"slumped column: {edge}"
        high = "" if f.slenderness is None else f" {f.slenderness:.2f} of"
        return LAYER, (f"flat layer: {edge}; it is{high} its footprint radius high (below "
                       f"{c.min_column_slenderness:g})")
    if f.plateau_ratio is not None and f.plateau_ratio > c.max_pile_plateau:
        return PARTIAL, (f"slumped column or frustum: its flat top spans {f.plateau_ratio:.2f} of "
                         f"its footprint radius (above {c.max_pile_plateau:g})")
    return PILE, ""


@dataclass
class HeapMeasurement:
    regime: str                             # one of REGIMES
    reason: str                             # why it is not a pile ("" for a pile)
    flank_slope_deg: Optional[float]        # mean over the fitted sectors, if enough fitted
    flank_slope_std_deg: Optional[float]
    height_m: float
    base_radius_m: Optional[float]
    n_beads: int
    centre: tuple                           # (x, y) of the heap axis, m
    base_z: float                           # m
    diameter: float                         # m, the median bead diameter
    features: ShapeFeatures
    settled_height_m: Optional[float]       # the settled column's height, if known
    footprint_radius_m: float               # mean over the sectors of the footprint's radius
    footprint_reach_m: float                # the footprint's farthest point from the base's axis
    disk_radius_m: Optional[float]          # the base's radius, if known
    n_beads_lost: Optional[int]             # beads lost over the base's edge, if counted
    sectors: pd.DataFrame = field(repr=False)   # one row per sector: its fit
    profile: pd.DataFrame = field(repr=False)   # one row per (sector, radial bin)

    @property
    def angle_deg(self) -> Optional[float]:
        """The angle of repose: the flank slope of a pile, None for any other regime."""
        return self.flank_slope_deg if self.regime == PILE else None

    @property
    def angle_std_deg(self) -> Optional[float]:
        return self.flank_slope_std_deg if self.regime == PILE else None

    def to_dict(self) -> dict:
        """The JSON-ready summary: numbers in SI units and degrees; None where not measured."""
        f = self.features
        note = None
        if self.regime != PILE and self.flank_slope_deg is not None:
            note = f"the flank slope of a {self.regime} is not an angle of repose"
        return {
            "regime": self.regime,
            "regime_reason": self.reason,
            "angle_of_repose_deg": self.angle_deg,
            "angle_std_deg": self.angle_std_deg,
            "flank_slope_deg": self.flank_slope_deg,
            "flank_slope_std_deg": self.flank_slope_std_deg,
            "flank_slope_note": note,
            "height_m": self.height_m,
            "base_radius_m": self.base_radius_m,
            "n_beads": self.n_beads,
            "n_sectors": f.n_sectors,
            "n_sectors_fitted": f.n_sectors_fitted,
            "sector_angles_deg": [None if np.isnan(a) else float(a)
                                  for a in self.sectors["angle_deg"]],
            "centre_m": [float(c) for c in self.centre],
            "base_z_m": self.base_z,
            "bead_diameter_m": self.diameter,
            "plateau_ratio": f.plateau_ratio,
            "slenderness": f.slenderness,
            "height_ratio": f.height_ratio,
            "settled_height_m": self.settled_height_m,
            "disk_radius_m": self.disk_radius_m,
            "footprint_radius_m": self.footprint_radius_m,
            "footprint_reach_m": self.footprint_reach_m,
            "edge_clearance_diameters": f.edge_clearance_diameters,
            "n_beads_lost": self.n_beads_lost,
            "lost_fraction": f.lost_fraction,
        }


def _bead_radius(frame, default_radius):
    if "radius" in frame.columns:
        return frame["radius"].to_numpy(float)
    return np.full(len(frame), default_radius)


def heap_centre(frame, base_z=None, default_radius=1e-3) -> tuple:
    """The heap axis: mean (x, y) of the beads whose tops are in the upper half of the pile."""
    top = frame["z"].to_numpy(float) + _bead_radius(frame, default_radius)
    low = top.min() if base_z is None else base_z
    upper = top >= low + 0.5 * (top.max() - low)
    return float(frame["x"].to_numpy()[upper].mean()), float(frame["y"].to_numpy()[upper].mean())


def surface_profile(frame, centre, n_sectors=8, bin_width=2e-3, column_width=4e-3, base_z=0.0,
                    default_radius=1e-3) -> pd.DataFrame:
    """The free surface around `centre`, per sector and radial bin of width `bin_width` (m).

    The floor is cut into square columns of side `column_width`; the highest bead top in a column
    (above `base_z`) is that column's surface point. Columns have equal areas, so the surface
    point lies at the same mean depth below the true surface everywhere, and the slope is not
    biased by how many beads a bin holds (the maximum over a whole bin would be: outer bins
    hold more beads). Each surface point goes to the sector and radial bin of its bead; a bin's
    `r_m` and `z_m` are the means over its surface points, `n_columns` their number. Empty bins
    are absent.
    """
    dx = frame["x"].to_numpy(float) - centre[0]
    dy = frame["y"].to_numpy(float) - centre[1]
    top = frame["z"].to_numpy(float) + _bead_radius(frame, default_radius) - base_z
    column = np.floor(np.column_stack([dx, dy]) / column_width).astype(np.int64)
    key = (column[:, 0] - column[:, 0].min()) * (column[:, 1].max() - column[:, 1].min() + 1) \
        + column[:, 1] - column[:, 1].min()
    order = np.lexsort((top, key))
    highest = order[np.r_[key[order][1:] != key[order][:-1], True]]   # last of each column
    dx, dy, top = dx[highest], dy[highest], top[highest]
    r = np.hypot(dx, dy)
    sector = np.minimum((np.mod(np.arctan2(dy, dx), 2 * math.pi) / (2 * math.pi)
                         * n_sectors).astype(int), n_sectors - 1)
    surface = pd.DataFrame({"sector": sector, "bin": np.floor(r / bin_width).astype(int),
                            "r_m": r, "z_m": top})
    profile = (surface.groupby(["sector", "bin"])
               .agg(r_m=("r_m", "mean"), z_m=("z_m", "mean"), n_columns=("z_m", "size"))
               .reset_index())
    profile.insert(1, "sector_centre_deg", (profile["sector"] + 0.5) * 360.0 / n_sectors)
    return profile


def fit_flank(sector_profile, height, cap_fraction=0.8, toe_fraction=0.2, toe_height=0.0) -> dict:
    """Fit a line to the flank of one sector's profile (rows sorted or not, one sector).

    Returns the fit (`slope`, `intercept` in m, `angle_deg`, `base_radius_m` where the line comes
    down to `toe_height` above the base, `n_points`,
    `r_min_m`, `r_max_m`, `cap_radius_m`, `footprint_m`) and `flank`, a boolean array marking the
    rows used, in the order of `sector_profile`. angle_deg is NaN if fewer than two bins qualify.
    """
    order = np.argsort(sector_profile["bin"].to_numpy())
    bins = sector_profile["bin"].to_numpy()[order]
    r = sector_profile["r_m"].to_numpy(float)[order]
    z = sector_profile["z_m"].to_numpy(float)[order]
    cap_level, toe_level = cap_fraction * height, toe_fraction * height
    capped = np.flatnonzero(z >= cap_level)
    first = capped[-1] + 1 if capped.size else 0
    # The flank ends at the first bin below the toe level.
    stop = np.flatnonzero(z[first:] < toe_level)
    last = first + (stop[0] if stop.size else len(z) - first)
    flank_sorted = np.zeros(len(z), dtype=bool)
    flank_sorted[first:last] = True
    above_toe = np.flatnonzero(z >= toe_level)
    result = {
        "cap_radius_m": float(r[capped[-1]]) if capped.size else 0.0,
        "footprint_m": float(r[above_toe[-1]]) if above_toe.size else 0.0,
        "n_points": int(flank_sorted.sum()),
        "slope": np.nan, "intercept": np.nan, "angle_deg": np.nan, "base_radius_m": np.nan,
        "r_min_m": np.nan, "r_max_m": np.nan,
    }
    if result["n_points"] >= 2:
        slope, intercept = np.polyfit(r[flank_sorted], z[flank_sorted], 1)
        result.update(slope=float(slope), intercept=float(intercept),
                      r_min_m=float(r[flank_sorted].min()), r_max_m=float(r[flank_sorted].max()))
        if slope < 0:
            result.update(angle_deg=math.degrees(math.atan(-slope)),
                          base_radius_m=float((toe_height - intercept) / slope))
    flank = np.zeros(len(z), dtype=bool)
    flank[order] = flank_sorted
    result["flank"] = flank
    return result


def footprint_reach(sectors: pd.DataFrame, centre, base_centre) -> float:
    """The largest distance (m) from `base_centre` of the sectors' footprint points (each at its
    footprint radius from the heap axis `centre`, in the direction of its sector's centre)."""
    phi = np.radians(sectors["sector_centre_deg"].to_numpy(float))
    r = sectors["footprint_m"].fillna(0.0).to_numpy(float)
    x = centre[0] - base_centre[0] + r * np.cos(phi)
    y = centre[1] - base_centre[1] + r * np.sin(phi)
    return float(np.hypot(x, y).max())


def measure_heap(frame, centre=None, base_z=None, criteria=HeapCriteria(),
                 default_radius=1e-3, settled_height=None, disk_radius=None,
                 base_centre=(0.0, 0.0), n_lost=None) -> HeapMeasurement:
    """Measure the heap in `frame` (columns x, y, z and optionally radius, in m).

    `centre` is the (x, y) of the heap axis (default: heap_centre), `base_z` the floor height
    (default: the lowest bead bottom), `settled_height` the height (m) of the column the heap
    came from, if known: it gives the height ratio. `disk_radius` (m) is the radius of the base
    around `base_centre`, if it is finite: it gives the footprint's clearance from its edge.
    `n_lost` is the number of beads that fell over that edge (not in `frame`), if counted.
    """
    radius = _bead_radius(frame, default_radius)
    n_beads = len(frame)
    if n_beads == 0:
        raise ValueError("measure_heap: the snapshot holds no beads")
    if settled_height is not None and not settled_height > 0:
        raise ValueError(f"measure_heap: the settled height must be positive, got {settled_height}")
    diameter = float(2 * np.median(radius))
    if base_z is None:
        base_z = float((frame["z"].to_numpy(float) - radius).min())
    if centre is None:
        centre = heap_centre(frame, base_z, default_radius)
    bin_width = criteria.bin_width or diameter
    column_width = criteria.column_width or 2 * diameter
    profile = surface_profile(frame, centre, criteria.n_sectors, bin_width, column_width, base_z,
                              default_radius)
    height = float(profile["z_m"].max())
    profile["flank"] = False
    fits = []
    for sector in range(criteria.n_sectors):
        rows = profile.index[profile["sector"] == sector]
        fit = {"sector": sector, "sector_centre_deg": (sector + 0.5) * 360.0 / criteria.n_sectors}
        if len(rows):
            result = fit_flank(profile.loc[rows], height, criteria.cap_fraction,
                               criteria.toe_fraction, toe_height=diameter / 2)
            profile.loc[rows, "flank"] = result.pop("flank")
            if result["n_points"] < criteria.min_flank_bins:
                result.update(angle_deg=np.nan, base_radius_m=np.nan)
            fit.update(result)
        fits.append(fit)
    sectors = pd.DataFrame(fits).reindex(columns=[
        "sector", "sector_centre_deg", "angle_deg", "slope", "intercept", "base_radius_m",
        "n_points", "r_min_m", "r_max_m", "cap_radius_m", "footprint_m"])

    footprint = sectors["footprint_m"].mean()
    reach = footprint_reach(sectors, centre, base_centre)
    fitted = sectors["angle_deg"].dropna()
    # The flank slope and base radius once at least half of the sectors have a flank.
    measurable = len(fitted) >= math.ceil(criteria.n_sectors / 2)
    slope = float(fitted.mean()) if measurable else None
    slope_std = (float(fitted.std(ddof=1)) if len(fitted) > 1 else 0.0) if measurable else None
    base_radius = float(sectors.loc[fitted.index, "base_radius_m"].mean()) if measurable else None
    features = ShapeFeatures(
        n_beads=n_beads, height_diameters=height / diameter,
        plateau_ratio=float(sectors["cap_radius_m"].mean() / footprint) if footprint > 0 else None,
        slenderness=float(height / footprint) if footprint > 0 else None,
        n_sectors=criteria.n_sectors, n_sectors_fitted=int(len(fitted)), flank_slope_deg=slope,
        height_ratio=None if settled_height is None else height / settled_height,
        edge_clearance_diameters=None if disk_radius is None else (disk_radius - reach) / diameter,
        lost_fraction=None if n_lost is None else n_lost / (n_beads + n_lost))
    regime, reason = classify_regime(features, criteria)
    return HeapMeasurement(regime, reason, slope, slope_std, height, base_radius, n_beads,
                           tuple(centre), base_z, diameter, features, settled_height,
                           float(footprint), reach, disk_radius, n_lost, sectors, profile)
