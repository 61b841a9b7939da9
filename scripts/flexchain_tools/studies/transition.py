"""The column-to-pile transition: the shape of the lift's heap against the settled column's
aspect ratio H/D, per chain length (Sarate, Murthy and Sharma, Soft Matter 18, 2054 (2022)).

From a sweep's results.csv over M x H/D with replicas: transition.csv (one row per replica, with
its shape), transition.json (per M: the critical aspect ratio, where half of the replicas are
cones, with its bracket; the plateau angle of the cones above it; the toppled columns apart)
and transition.png (theta/90 deg against H/D as the lab plots it, and the height ratio).

A replica's shape is its regime, except that a pile or a slumped column whose sectors' flank
slopes spread by more than TOPPLED_SECTOR_SPREAD_DEG is `toppled`: a column that fell over to
one side, steep on one side and shallow on the other, not a cone (docs/repose.md, "Shapes of
the transition"). A pile that is not toppled is a `cone`.
"""
import json
import math
import statistics
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.optimize import minimize

from flexchain_tools.core.atomic import atomic_path, write_text_atomic
from flexchain_tools.measure.repose import COLUMN, PARTIAL, PILE, REGIMES

CONE, TOPPLED = "cone", "toppled"
# The sectors' flank slopes of the lift's cones spread by at most 3.5 deg (standard deviation
# over 8 sectors, 41 heaps of single beads at D = 16 mm); those of columns of chains of 12 that
# fell over by 12.2 to 20.2 deg (docs/repose.md, "Shapes of the transition").
TOPPLED_SECTOR_SPREAD_DEG = 8.0
TRANSITION_COLUMNS = ["chain_length", "aspect_ratio", "seed", "regime", "shape", "height_ratio",
                      "angle_of_repose_deg", "flank_slope_deg", "sector_std_deg",
                      "centre_offset_m", "settled_aspect_ratio", "plateau_ratio", "n_beads",
                      "mu", "run_dir"]


def heap_shape(regime, sector_spread_deg) -> str:
    """`toppled` for a pile or a partial whose sectors' slopes spread by more than
    TOPPLED_SECTOR_SPREAD_DEG, `cone` for any other pile (also one whose spread is unknown: a
    row recorded before the spread was), else the regime."""
    spread_known = sector_spread_deg is not None and not pd.isna(sector_spread_deg)
    if regime in (PILE, PARTIAL) and spread_known and sector_spread_deg > TOPPLED_SECTOR_SPREAD_DEG:
        return TOPPLED
    return CONE if regime == PILE else regime


def transition_table(results: pd.DataFrame) -> pd.DataFrame:
    """The replica rows of a sweep's results, with their shape, as transition.csv has them."""
    replicas = results[(results["row"] == "replica") & results["regime"].isin(REGIMES)]
    table = replicas.reindex(columns=TRANSITION_COLUMNS)
    table["shape"] = [heap_shape(regime, spread) for regime, spread
                      in zip(table["regime"], table["sector_std_deg"])]
    return table.sort_values(["chain_length", "aspect_ratio", "seed"]).reset_index(drop=True)


def _shapes(table: pd.DataFrame) -> pd.Series:
    """The shapes of a transition table; a table written before shapes were has only regimes
    (its piles count as cones)."""
    if "shape" in table:
        return table["shape"]
    return table["regime"].map(lambda regime: CONE if regime == PILE else regime)


def _points(rows: pd.DataFrame) -> pd.DataFrame:
    """One row per aspect ratio of `rows` (with their shapes): the mean H/D its settles
    reached, the fraction of cones and of toppled columns, the replicas, and the cones' mean
    angle with its standard error."""
    points = []
    for aspect_ratio, group in rows.groupby("aspect_ratio"):
        angles = _cone_angles(group, [aspect_ratio])
        n = len(angles)
        points.append({"aspect_ratio": float(aspect_ratio),
                       "reached": float(group["settled_aspect_ratio"].mean()),
                       "replicas": int(len(group)),
                       "cones": float((group["shape"] == CONE).mean()),
                       "toppled": float((group["shape"] == TOPPLED).mean()),
                       "cone_angle_mean_deg": float(angles.mean()) if n else None,
                       "cone_angle_sem_deg": (float(angles.std(ddof=1) / math.sqrt(n))
                                              if n >= 2 else None),
                       "n_cones": n})
    return pd.DataFrame(points).sort_values("reached").reset_index(drop=True)


def fitted_midpoint(reached, outcomes) -> tuple:
    """The H/D at which a logistic curve in ln(H/D), fitted to the replicas' outcomes (1: a
    cone) by maximum likelihood, passes one half; and how it was found. When no cone lies
    below the highest non-cone (the replicas separate perfectly) the likelihood has no maximum:
    then the geometric mean of the highest non-cone's and the lowest cone's H/D."""
    x, y = np.log(np.asarray(reached, float)), np.asarray(outcomes, float)
    if not (0 < y.sum() < len(y)):
        return None, "no cones or only cones: no midpoint"
    highest_miss, lowest_cone = x[y == 0].max(), x[y == 1].min()
    if highest_miss < lowest_cone:
        return (float(math.exp(0.5 * (highest_miss + lowest_cone))),
                "the replicas separate perfectly: the geometric mean of the bracket")

    def neg_log_likelihood(params):
        centre, log_width = params
        z = (x - centre) / math.exp(log_width)
        # log(1 + e^-z) and log(1 + e^z), without overflow
        return float(np.sum(y * np.logaddexp(0, -z) + (1 - y) * np.logaddexp(0, z)))

    start = [0.5 * (highest_miss + lowest_cone), math.log(max(x.std(), 0.1))]
    fit = minimize(neg_log_likelihood, start, method="Nelder-Mead",
                   options={"xatol": 1e-8, "fatol": 1e-10, "maxiter": 4000})
    return float(math.exp(fit.x[0])), "logistic fit in ln(H/D) to every replica"


def plateau(points: pd.DataFrame, rows: pd.DataFrame, above: float) -> dict:
    """The cones' angle where it no longer changes with H/D: from the highest aspect ratio down
    to `above` (the bracket's upper end), over the points where most replicas are cones with at
    least 2 of them, a point joins while its mean lies within 2 standard errors (combined) of
    the mean of those above it. Needs 2 points."""
    candidates = points[(points["reached"] >= above) & (points["cones"] >= 0.5)
                        & (points["n_cones"] >= 2)].sort_values("reached", ascending=False)
    chosen = []
    for point in candidates.itertuples():
        if chosen:
            angles = _cone_angles(rows, [p.aspect_ratio for p in chosen])
            sem = angles.std(ddof=1) / math.sqrt(len(angles))
            gap = abs(point.cone_angle_mean_deg - angles.mean())
            if gap > 2 * math.hypot(sem, point.cone_angle_sem_deg):
                break
        chosen.append(point)
    if len(chosen) < 2:
        return {"plateau_angle_deg": None, "plateau_angle_sem_deg": None,
                "plateau_aspect_ratios": [p.aspect_ratio for p in chosen],
                "plateau_note": "no plateau: fewer than 2 aspect ratios above the transition "
                                "with cones whose angles agree"}
    angles = _cone_angles(rows, [p.aspect_ratio for p in chosen])
    return {"plateau_angle_deg": float(angles.mean()),
            "plateau_angle_sem_deg": float(angles.std(ddof=1) / math.sqrt(len(angles))),
            "plateau_aspect_ratios": sorted(p.aspect_ratio for p in chosen),
            "plateau_note": f"{len(angles)} cones at H/D "
                            + ", ".join(f"{p.reached:.3g}" for p in sorted(
                                chosen, key=lambda p: p.reached))}


def _cone_angles(rows, aspect_ratios) -> pd.Series:
    """The angles of the cones among `rows` (with their shapes) at `aspect_ratios`."""
    picked = rows[rows["aspect_ratio"].isin(aspect_ratios) & (rows["shape"] == CONE)]
    return picked["angle_of_repose_deg"].dropna()


def critical_aspect_ratios(table: pd.DataFrame) -> dict:
    """Per chain length: the points (_points); the bracket, the first pair of aspect ratios
    from below between which the cone fraction rises through one half, and the critical H/D
    in it (fitted_midpoint, over every replica), or a note why there is none; the plateau
    angle above it (plateau); and the toppled columns' mean flank slope, apart from the cones'."""
    result = {}
    for m, rows in table.assign(shape=_shapes(table)).groupby("chain_length"):
        points = _points(rows)
        entry = {"points": points.to_dict("records"), "bracket": None,
                 "critical_aspect_ratio": None, "critical_method": None, "note": ""}
        for below, above in zip(points.itertuples(), points.iloc[1:].itertuples()):
            if below.cones < 0.5 <= above.cones:
                entry["bracket"] = [below.reached, above.reached]
                break
        else:
            if not points.empty and (points["cones"] >= 0.5).all():
                entry["note"] = (f"not bracketed: half or more of the replicas are cones down "
                                 f"to H/D = {points['reached'].iloc[0]:.3g}; the transition "
                                 f"lies lower")
            elif not points.empty and (points["cones"] < 0.5).all():
                entry["note"] = (f"not bracketed: fewer than half of the replicas are cones up "
                                 f"to H/D = {points['reached'].iloc[-1]:.3g}; the transition "
                                 f"lies higher")
            else:
                entry["note"] = "not bracketed: the cone fraction never rises through one half"
        if entry["bracket"]:
            reached = rows["aspect_ratio"].map(points.set_index("aspect_ratio")["reached"])
            value, method = fitted_midpoint(reached, (rows["shape"] == CONE).astype(int))
            low, high = entry["bracket"]
            if value is not None and not low <= value <= high:
                method += " (outside the bracket: cones and others mix beyond it)"
            entry["critical_aspect_ratio"], entry["critical_method"] = value, method
        lowest = entry["bracket"][1] if entry["bracket"] else (
            points["reached"].iloc[0] if entry["note"].endswith("lies lower") else math.inf)
        entry.update(plateau(points, rows, lowest))
        toppled = rows.loc[rows["shape"] == TOPPLED, "flank_slope_deg"].dropna() \
            if "flank_slope_deg" in rows else pd.Series(dtype=float)
        entry.update({"n_toppled": int(len(toppled)),
                      "toppled_flank_mean_deg": float(toppled.mean()) if len(toppled) else None,
                      "toppled_flank_sem_deg": (float(toppled.std(ddof=1)
                                                      / math.sqrt(len(toppled)))
                                                if len(toppled) >= 2 else None)})
        result[int(m)] = entry
    return result


def write_transition(results: pd.DataFrame, out_dir) -> dict:
    """transition.csv, transition.json and transition.png in out_dir; returns the critical
    aspect ratios (critical_aspect_ratios)."""
    out_dir = Path(out_dir)
    table = transition_table(results)
    with atomic_path(out_dir / "transition.csv") as path:
        table.to_csv(path, index=False)
    critical = critical_aspect_ratios(table)
    write_text_atomic(out_dir / "transition.json", json.dumps(
        {str(m): entry for m, entry in critical.items()}, indent=2) + "\n")
    plot_transition(table, critical, out_dir / "transition.png")
    return critical


def lab_angle(row) -> float:
    """theta/90 deg of a replica as the lab plots it: a standing column 1, a cone its angle of
    repose, a toppled or slumped column its mean flank slope; NaN for a layer or an edge."""
    if row["regime"] == COLUMN:
        return 1.0
    angle = row["angle_of_repose_deg"] if row["shape"] == CONE else row.get("flank_slope_deg")
    return angle / 90.0 if angle is not None and not pd.isna(angle) else math.nan


def tick_values(aspect_ratios) -> list:
    """The study's aspect ratios as the ticks of a log axis: one per group of values within 10%
    of each other (a whole number of chains gives each M a slightly different H/D), at the
    group's median to 2 digits."""
    groups = []
    for value in sorted(aspect_ratios):
        if groups and value <= 1.1 * groups[-1][0]:
            groups[-1].append(value)
        else:
            groups.append([value])
    return [float(f"{statistics.median(group):.2g}") for group in groups]


def plot_transition(table: pd.DataFrame, critical: dict, path):
    """Left, the lab's axes: theta/90 deg of every replica against the H/D its settle reached,
    one colour per M (filled: cones and standing columns, joined by their mean per aspect
    ratio; x: toppled columns; open: slumped ones), the critical aspect ratio dotted. Right,
    the height ratio (heap over settled column) of every replica."""
    from matplotlib.ticker import NullFormatter   # matplotlib when needed
    from flexchain_tools.measure.figures import new_figure, save_png

    table = table.assign(shape=_shapes(table))
    table = table.assign(theta=[lab_angle(row) for row in table.to_dict("records")])
    figure, (angles, heights) = new_figure(1, 2, figsize=(10, 4))
    for i, (m, rows) in enumerate(table.groupby("chain_length")):
        colour = f"C{i}"
        standing = rows["shape"].isin([CONE, COLUMN])
        toppled = rows["shape"] == TOPPLED
        slumped = rows["shape"] == PARTIAL
        x = rows["settled_aspect_ratio"]
        angles.scatter(x[standing], rows.loc[standing, "theta"], color=colour, s=18)
        angles.scatter(x[toppled], rows.loc[toppled, "theta"], color=colour, marker="x", s=24)
        angles.scatter(x[slumped], rows.loc[slumped, "theta"], facecolors="none",
                       edgecolors=colour, s=18)
        means = (rows[standing].groupby("aspect_ratio")[["settled_aspect_ratio", "theta"]]
                 .mean().sort_values("settled_aspect_ratio"))
        angles.plot(means["settled_aspect_ratio"], means["theta"], color=colour,
                    label=f"M = {m}")
        heights.scatter(x[rows["shape"] == CONE], rows.loc[rows["shape"] == CONE,
                                                           "height_ratio"], color=colour, s=18)
        heights.scatter(x[rows["shape"] != CONE], rows.loc[rows["shape"] != CONE,
                                                           "height_ratio"],
                        facecolors="none", edgecolors=colour, s=18)
        value = critical.get(int(m), {}).get("critical_aspect_ratio")
        for axes in (angles, heights):
            if value is not None:
                axes.axvline(value, color=colour, ls=":", lw=1)
            axes.set_xscale("log")
            axes.set_xlabel("aspect ratio H/D of the settled column")
    ticks = tick_values(table["aspect_ratio"].dropna())
    for axes in (angles, heights):
        axes.xaxis.set_minor_formatter(NullFormatter())
        axes.set_xticks(ticks, [f"{t:g}" for t in ticks])
    angles.set_ylim(0, 1.05)
    angles.set_ylabel("theta / 90 deg (standing column: 1)")
    angles.set_title("filled: cones, columns; x: toppled; open: slumped (flank)", fontsize=9)
    heights.set_ylabel("height ratio (heap / settled column)")
    heights.set_title("filled: cones; dotted: half are cones", fontsize=9)
    if not table.empty:
        angles.legend(fontsize=8)
    figure.tight_layout()
    save_png(figure, path)
