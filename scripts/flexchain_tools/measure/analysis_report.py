"""`analyse`: chain-aware statistics of a run folder's dumps, as tables and plots.

For every dumped step (dump/heap.<step>.dump with links/links.<step>.dump) it computes
chain_statistics.snapshot_statistics and writes, into the output folder, each file whole or not
at all:
  analysis.csv       one row per snapshot (step, time_s, phase, z_mean, ..., core_packing_fraction)
  links.csv          one row per link and snapshot: beads, chain, gap, state, tension, midpoint
  chains.csv         one row per chain and snapshot: end-to-end distance, radius of gyration
  histograms.png     the last snapshot: gaps, tensions, flex angles, coordination
  time_series.png    coordination, link states, angles at the stop and core packing over time,
                     with the phase boundaries of the log
"""
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from flexchain_tools.core.atomic import atomic_path
from flexchain_tools.core.errors import UserError
from flexchain_tools.measure.chain_statistics import (BEAD_COLUMNS, STOP_TOLERANCE_DEG,
                                                      snapshot_statistics)
from flexchain_tools.measure.dump import dump_steps, read_links, read_snapshot
from flexchain_tools.measure.run_folder import RunFolder

SUMMARY_COLUMNS = [
    "step", "time_s", "phase", "n_beads", "n_links", "n_contacts", "z_mean", "z_nc_mean",
    "z_nc_same_chain_mean", "z_nc_other_chain_mean", "z_links_mean", "taut_fraction",
    "slack_fraction", "touching_fraction", "tension_mean_n", "tension_max_n", "n_angles",
    "at_stop_fraction", "flex_angle_mean_deg", "core_packing_fraction", "core_radius_m",
    "core_bottom_m", "core_top_m", "core_beads", "heap_regime", "angle_of_repose_deg",
    "heap_height_m", "end_to_end_mean_m", "radius_of_gyration_mean_m"]


@dataclass
class Analysis:
    run: RunFolder
    summary: pd.DataFrame    # analysis.csv
    links: pd.DataFrame      # links.csv
    chains: pd.DataFrame     # chains.csv
    last: object             # the SnapshotStatistics of the last step (for the histograms)
    phases: pd.DataFrame     # RunFolder.phases()
    settings: dict


def snapshots(target):
    """(run folder, [(step, bead dump, links dump)]) for a run folder (its periodic dumps) or a
    dump file in one (its snapshots, with the run's links dumps of the same steps)."""
    target = Path(target)
    if target.is_dir():
        run = RunFolder.open(target)
        return run, [(step, run.dump_path(step), run.links_path(step)) for step in run.steps()]
    if not target.exists():
        raise UserError(f"{target} does not exist: give a heap run folder or a dump in one")
    run = RunFolder.of_dump(target)
    # final.dump has its links in final.links.dump; a periodic dump in links/links.<step>.dump.
    paired = target.with_name(f"{target.stem}.links.dump")
    return run, [(step, target, paired if paired.is_file() else run.links_path(step))
                 for step in dump_steps(target)]


def analyse(target, stop_tolerance_deg=STOP_TOLERANCE_DEG) -> Analysis:
    """The statistics of every snapshot of `target` (a run folder or a dump in one)."""
    run, files = snapshots(target)
    settings = run.settings()
    l0, theta0, dt = (float(settings[name]) for name in ("l0", "theta0", "dt"))
    phases = run.phases()
    # The pour's beads that rolled off the disk lie on the catch plane below z = 0.
    heap_min_z = 0.0 if run.protocol == "pour" else None
    rows, link_tables, chain_tables, stats = [], [], [], None
    for step, dump, links_dump in files:
        if not links_dump.is_file():
            raise UserError(f"{links_dump} is missing: step {step} of {dump} needs the links "
                            "dump of the same step")
        atoms = read_snapshot(dump, step, require=("id", *BEAD_COLUMNS)).atoms
        links = read_links(links_dump, step)
        stats = snapshot_statistics(atoms, links, l0, theta0, step=step,
                                    stop_tolerance_deg=stop_tolerance_deg,
                                    heap_min_z=heap_min_z)
        rows.append({**stats.summary, "time_s": step * dt, "phase": phase_at(phases, step)})
        link_tables.append(stats.links.assign(step=step))
        chain_tables.append(stats.chains.assign(step=step))
    summary = pd.DataFrame(rows)[SUMMARY_COLUMNS]
    return Analysis(run, summary, _step_first(link_tables), _step_first(chain_tables), stats,
                    phases, settings)


def _step_first(tables):
    table = pd.concat(tables, ignore_index=True)
    return table[["step", *[c for c in table.columns if c != "step"]]]


def phase_at(phases: pd.DataFrame, step: int) -> str:
    """The phase that began last at or before `step` ("" before the first)."""
    started = phases[phases["start_step"] <= step]
    return started["phase"].iloc[-1] if len(started) else ""


def write_analysis(analysis: Analysis, out_dir) -> list:
    """analysis.csv, links.csv, chains.csv and the two plots in out_dir; returns their paths."""
    from flexchain_tools.measure.analysis_plot import plot_histograms, plot_time_series

    out_dir = Path(out_dir)
    written = []
    for name, table in (("analysis.csv", analysis.summary), ("links.csv", analysis.links),
                        ("chains.csv", analysis.chains)):
        with atomic_path(out_dir / name) as temporary:
            table.to_csv(temporary, index=False)
        written.append(out_dir / name)
    plot_histograms(analysis.last, analysis.settings, out_dir / "histograms.png")
    plot_time_series(analysis.summary, analysis.phases, float(analysis.settings["dt"]),
                     out_dir / "time_series.png")
    return written + [out_dir / "histograms.png", out_dir / "time_series.png"]
