"""The column-to-pile transition: the regime of the lift's heap against the settled column's
aspect ratio H/D, per chain length (Sarate, Murthy and Sharma, Soft Matter 18, 2054 (2022)).

From a sweep's results.csv over M x H/D with replicas: transition.csv (one row per replica),
the critical aspect ratio per M, where half of the replicas are piles (transition.json), and
transition.png (the height ratio against H/D, one curve per M).
"""
import json
from pathlib import Path

import pandas as pd

from flexchain_tools.core.atomic import atomic_path, write_text_atomic
from flexchain_tools.measure.repose import PILE, REGIMES

TRANSITION_COLUMNS = ["chain_length", "aspect_ratio", "seed", "regime", "height_ratio",
                      "angle_of_repose_deg", "settled_aspect_ratio", "plateau_ratio", "n_beads",
                      "mu", "run_dir"]


def transition_table(results: pd.DataFrame) -> pd.DataFrame:
    """The replica rows of a sweep's results, with the columns of transition.csv."""
    replicas = results[(results["row"] == "replica") & results["regime"].isin(REGIMES)]
    return (replicas.reindex(columns=TRANSITION_COLUMNS)
            .sort_values(["chain_length", "aspect_ratio", "seed"]).reset_index(drop=True))


def critical_aspect_ratios(table: pd.DataFrame) -> dict:
    """Per chain length: the H/D at which half of the replicas are piles, interpolated linearly
    in the pile fraction between the two aspect ratios that bracket one half (the first such
    pair from below), with the pile fraction at every aspect ratio and a note when no pair
    brackets it. The aspect ratio of a point is the mean that its replicas' settles reached."""
    result = {}
    for m, rows in table.groupby("chain_length"):
        points = (rows.groupby("aspect_ratio")
                  .agg(reached=("settled_aspect_ratio", "mean"),
                       piles=("regime", lambda r: float((r == PILE).mean())),
                       replicas=("regime", "size"))
                  .reset_index().sort_values("reached"))
        entry = {"points": points.to_dict("records"), "critical_aspect_ratio": None, "note": ""}
        pairs = list(zip(points.itertuples(), points.iloc[1:].itertuples()))
        for below, above in pairs:
            if below.piles < 0.5 <= above.piles:
                share = (0.5 - below.piles) / (above.piles - below.piles)
                entry["critical_aspect_ratio"] = below.reached + share * (above.reached
                                                                          - below.reached)
                break
        else:
            if not points.empty and (points["piles"] >= 0.5).all():
                entry["note"] = (f"not bracketed: half or more of the replicas are piles down "
                                 f"to H/D = {points['reached'].iloc[0]:.3g}; the transition "
                                 f"lies lower")
            elif not points.empty and (points["piles"] < 0.5).all():
                entry["note"] = (f"not bracketed: fewer than half of the replicas are piles up "
                                 f"to H/D = {points['reached'].iloc[-1]:.3g}; the transition "
                                 f"lies higher")
            else:
                entry["note"] = "not bracketed: the pile fraction never rises through one half"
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


def plot_transition(table: pd.DataFrame, critical: dict, path):
    """The height ratio of every replica against the H/D its settle reached, one colour per M
    (filled: piles, open: other regimes), the mean per aspect ratio joined, and the critical
    aspect ratio as a dotted line."""
    from flexchain_tools.measure.figures import new_figure, save_png  # matplotlib when needed

    figure, axes = new_figure()
    for i, (m, rows) in enumerate(table.groupby("chain_length")):
        colour = f"C{i}"
        piles = rows["regime"] == PILE
        axes.scatter(rows.loc[piles, "settled_aspect_ratio"], rows.loc[piles, "height_ratio"],
                     color=colour, s=18)
        axes.scatter(rows.loc[~piles, "settled_aspect_ratio"], rows.loc[~piles, "height_ratio"],
                     facecolors="none", edgecolors=colour, s=18)
        means = rows.groupby("aspect_ratio")[["settled_aspect_ratio", "height_ratio"]].mean()
        means = means.sort_values("settled_aspect_ratio")
        axes.plot(means["settled_aspect_ratio"], means["height_ratio"], color=colour,
                  label=f"M = {m}")
        value = critical.get(int(m), {}).get("critical_aspect_ratio")
        if value is not None:
            axes.axvline(value, color=colour, ls=":", lw=1)
    axes.set_xscale("log")
    axes.set_xlabel("aspect ratio H/D of the settled column")
    axes.set_ylabel("height ratio (heap / settled column)")
    axes.set_title("filled: piles; open: partial, column, layer or edge; dotted: half are piles",
                   fontsize=9)
    if not table.empty:
        axes.legend(fontsize=8)
    figure.tight_layout()
    save_png(figure, path)
