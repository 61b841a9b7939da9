"""The picture of a measured heap: a side view coloured by chain and the fitted surface profile
(a Figure of flexchain_tools.measure.figures: no backend chosen, a notebook's is left alone)."""
import math
import textwrap

import matplotlib
import numpy as np
from matplotlib.collections import EllipseCollection

from flexchain_tools.measure.figures import new_figure, save_png
from flexchain_tools.measure.repose import PILE


def plot_heap(frame, measurement, path, title=None):
    """Write a PNG to `path` (atomically): left, the beads seen from the side (x - x_c against z,
    coloured by molecule, i.e. by chain) with the mean fitted flanks; right, the surface profile
    of every sector with its fitted line (grey points lie outside the fitted flank)."""
    m = measurement
    fig, (side, prof) = new_figure(1, 2, figsize=(12, 4.8), width_ratios=[1.6, 1])
    x = (frame["x"].to_numpy(float) - m.centre[0]) * 1e3
    z = (frame["z"].to_numpy(float) - m.base_z) * 1e3
    colour_by = "mol" if "mol" in frame.columns else ("type" if "type" in frame.columns else None)
    colours = (frame[colour_by].to_numpy() % 20) if colour_by else "tab:blue"
    # Beads as discs of their own size; the far ones first, so that the near half (y > y_c)
    # covers them as in a photograph.
    order = np.argsort(frame["y"].to_numpy(float))
    radius = frame["radius"].to_numpy(float) if "radius" in frame.columns else \
        np.full(len(frame), m.diameter / 2)
    diameters = 2e3 * radius[order]
    beads = EllipseCollection(diameters, diameters, np.zeros(len(order)), units="xy",
                              offsets=np.column_stack([x[order], z[order]]),
                              offset_transform=side.transData, linewidths=0.2,
                              edgecolors="0.3")
    if colour_by:
        beads.set_array(colours[order])
        beads.set_cmap("tab20")
        beads.set_clim(0, 19)
    else:
        beads.set_facecolor("tab:blue")
    side.add_collection(beads)
    side.autoscale_view()
    if m.disk_radius_m is not None:   # the finite base's edge, as far as x goes from the axis
        for edge in (-m.disk_radius_m - m.centre[0], m.disk_radius_m - m.centre[0]):
            side.axvline(edge * 1e3, color="0.4", ls=":", lw=1)
        prof.axvline((m.disk_radius_m - math.hypot(*m.centre)) * 1e3, color="0.4", ls=":", lw=1)
    side.set_xlabel("x - x_axis (mm)")
    side.set_ylabel("height above base (mm)")
    side.set_aspect("equal")
    side.set_title(f"side view, coloured by {colour_by or 'bead'}", fontsize=10)

    fitted = m.sectors.dropna(subset=["angle_deg"])
    prof.scatter(m.profile["r_m"] * 1e3, m.profile["z_m"] * 1e3, s=8, c="0.75", label="surface")
    cmap = matplotlib.colormaps["hsv"]
    for _, row in m.sectors.iterrows():
        rows = m.profile[(m.profile["sector"] == row["sector"]) & m.profile["flank"]]
        colour = cmap(row["sector"] / max(len(m.sectors), 1))
        prof.scatter(rows["r_m"] * 1e3, rows["z_m"] * 1e3, s=10, color=colour)
        if not math.isnan(row["angle_deg"]):
            r = np.array([row["r_min_m"], row["r_max_m"]])
            prof.plot(r * 1e3, (row["intercept"] + row["slope"] * r) * 1e3, color=colour, lw=1)
    prof.set_xlabel("distance from the axis (mm)")
    prof.set_ylabel("surface height (mm)")
    prof.set_title(f"surface per sector ({len(fitted)} of {len(m.sectors)} fitted)", fontsize=10)

    if m.regime == PILE:
        slope = math.tan(math.radians(m.angle_deg))
        # the fitted flank from the heap's height down to the base
        r_top = max(0.0, m.base_radius_m - (m.height_m - m.diameter / 2) / slope)
        for sign in (-1, 1):
            r = np.array([r_top, m.base_radius_m])
            side.plot(sign * r * 1e3, (m.diameter / 2 + (m.base_radius_m - r) * slope) * 1e3,
                      "k--", lw=1.5)
        headline = (f"pile: angle of repose {m.angle_deg:.1f} ± {m.angle_std_deg:.1f} deg, "
                    f"height {m.height_m * 1e3:.1f} mm, cone base radius "
                    f"{m.base_radius_m * 1e3:.1f} mm, {m.n_beads} beads")
        if m.n_beads_lost is not None:
            headline += f", {m.n_beads_lost} lost over the base's edge"
    else:
        slope = "" if m.flank_slope_deg is None else \
            f", flank slope {m.flank_slope_deg:.1f} deg (not an angle of repose)"
        headline = f"{m.regime}: {m.reason}{slope} ({m.n_beads} beads)"
    headline = "\n".join(textwrap.wrap(headline, 150))
    fig.suptitle(f"{title}\n{headline}" if title else headline, fontsize=10)
    fig.tight_layout()
    save_png(fig, path, dpi=90)
