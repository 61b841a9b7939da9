"""The plots of `analyse`: histograms of one snapshot and time series against the run's phases."""
import numpy as np

from flexchain_tools.measure.figures import new_figure, save_png


def _save(figure, path):
    figure.tight_layout()
    save_png(figure, path, dpi=110)


def plot_histograms(stats, settings, path):
    """Gaps (with 0 and l0 marked), tensions, flex angles (theta0 marked) and the coordination
    numbers per bead, of one SnapshotStatistics."""
    l0, theta0 = float(settings["l0"]), float(settings["theta0"])
    figure, ((gaps, tensions), (angles, coordination)) = new_figure(2, 2, figsize=(10, 7.5))
    links = stats.links
    if len(links):
        gaps.hist(links["gap_m"] * 1e3, bins=60, color="tab:blue")
        tensions.hist(links["tension_n"] * 1e3, bins=60, color="tab:red", log=True)
    for value, label in ((0.0, "touching | slack"), (l0 * 1e3, "slack | taut (l0)")):
        gaps.axvline(value, color="k", linestyle="--", linewidth=0.8)
        gaps.annotate(label, (value, 0.97), xycoords=("data", "axes fraction"), rotation=90,
                      va="top", ha="right", fontsize=8)
    gaps.set_xlabel("link gap g = dist - r1 - r2 (mm)")
    gaps.set_ylabel("links")
    gaps.set_title(f"gaps: taut {stats.summary['taut_fraction']:.2f}, slack "
                   f"{stats.summary['slack_fraction']:.2f}, touching "
                   f"{stats.summary['touching_fraction']:.2f}", fontsize=10)
    tensions.set_xlabel("link tension (mN, > 0 pulls the beads together)")
    tensions.set_ylabel("links")
    if len(stats.angles):
        angles.hist(stats.angles["theta_deg"], bins=np.linspace(min(90.0, theta0 - 10), 180, 91),
                    color="tab:green")
    angles.axvline(theta0, color="k", linestyle="--", linewidth=0.8)
    angles.set_xlabel("flex angle (deg, 180 = straight)")
    angles.set_ylabel("vertices")
    angles.set_title(f"at the stop theta0 = {theta0:g} deg: "
                     f"{stats.summary['at_stop_fraction']:.2f}", fontsize=10)
    beads = stats.beads
    top = int(max(beads["z"].max(), 1))
    edges = np.arange(-0.5, top + 1.5)
    for column, label in (("z", "Z = Z_nc + Z_links"), ("z_nc", "Z_nc"), ("z_links", "Z_links")):
        coordination.hist(beads[column], bins=edges, histtype="step", linewidth=1.5, label=label)
    coordination.set_xlabel("contacts per bead")
    coordination.set_ylabel("beads")
    coordination.legend(fontsize=8)
    figure.suptitle(f"step {stats.step}", fontsize=11)
    _save(figure, path)


def plot_time_series(summary, phases, dt, path):
    """Coordination, link states and angles at the stop, and the core packing fraction against
    time, with a line where each phase of the log begins (at start_step * dt)."""
    figure, (coordination, states, packing) = new_figure(3, 1, figsize=(8, 9), sharex=True)
    t = summary["time_s"]
    for column, label in (("z_mean", "Z"), ("z_nc_mean", "Z_nc"),
                          ("z_nc_same_chain_mean", "Z_nc same chain"),
                          ("z_nc_other_chain_mean", "Z_nc other chains"),
                          ("z_links_mean", "Z_links")):
        coordination.plot(t, summary[column], marker=".", label=label)
    coordination.set_ylabel("per bead (mean)")
    for column, label in (("taut_fraction", "taut links"), ("slack_fraction", "slack links"),
                          ("touching_fraction", "touching links"),
                          ("at_stop_fraction", "flex angles at the stop")):
        states.plot(t, summary[column], marker=".", label=label)
    states.set_ylabel("fraction")
    packing.plot(t, summary["core_packing_fraction"], marker=".", color="k")
    packing.set_ylabel("core packing fraction")
    packing.set_xlabel("time (s)")
    for axes in (coordination, states, packing):
        for start in phases["start_step"]:
            axes.axvline(start * dt, color="0.5", linestyle=":", linewidth=1)
        axes.grid(alpha=0.3)
    for phase, start in zip(phases["phase"], phases["start_step"]):
        coordination.annotate(phase, (start * dt, 1.01), xycoords=("data", "axes fraction"),
                              fontsize=8)
    coordination.legend(fontsize=8, loc="best")
    states.legend(fontsize=8, loc="best")
    _save(figure, path)
