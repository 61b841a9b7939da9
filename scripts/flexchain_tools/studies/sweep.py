"""A grid of heap cases with replicas: run the missing replicas, collect results.csv, draw the
angle against each parameter that varies.

The sweep folder holds one replica set per case (replicas.py), named by heap.case_name, and
results.csv: one row per replica and one aggregate row per case (column `row`). A replica that
is complete in its folder, or listed in an earlier results.csv of the folder whose run folder is
gone (a study continued from its committed raw results), is not run again.

Every row records the code version that made it (provenance.CODE_COLUMNS). A sweep refuses to
keep replicas that this code would not make the same way (their run or measure identity is not
that of the run this code prepares for their case and seed, or they record none), unless
allow_mixed: the rows it keeps then get a CODE_NOTE, and the plots draw their cases open.
"""
import math
import numbers
from dataclasses import replace
from pathlib import Path

import pandas as pd

from flexchain_tools.core.atomic import atomic_path, locked_folder
from flexchain_tools.core.errors import UserError
from flexchain_tools.measure.repose import PILE, REGIMES
from flexchain_tools.measure.run_folder import load_results
from flexchain_tools.model.heap_case import (HeapCase, case_name, lift_to_collapse_ratio,
                                            make_case)
from flexchain_tools.running.heap import expected_version, recorded_version
from flexchain_tools.running.heap_runners import LocalRunner
from flexchain_tools.running.provenance import (CODE_COLUMNS, MIXED, describe, same_version,
                                                version_columns)
from flexchain_tools.studies.replicas import (RECORD_FIELDS, record_version, replica_dir,
                                              replica_seeds, run_replica_sets)

# The values that define a case in results.csv; the grid of a sweep varies some of them.
GRID_COLUMNS = ["protocol", "preset", "chain_length", "mu", "n_beads", "lift_speed", "kn",
                "aspect_ratio", "base", "tube_diameter_m", "feed_beads"]
RESULT_COLUMNS = GRID_COLUMNS + [
    "row", "seed", "regime", "angle_of_repose_deg", "sector_std_deg", "angle_std_deg",
    "angle_sem_deg", "n_replicas", "n_piles", "pile_fraction", "flank_slope_deg",
    "centre_offset_m",
    "height_ratio", "plateau_ratio", "settled_aspect_ratio", "settled_packing",
    "lift_to_collapse_ratio", "height_m",
    "base_radius_m", "n_sectors_fitted", "footprint_radius_m", "disk_radius_m", "n_beads_lost",
    "funnel_state", "n_beads_in_funnel", "funnel_end_time_s", "funnel_risen_m",
    "n_beads_not_poured",
    "max_overlap_at_rest", "mean_overlap_at_rest", "max_overlap_forming", "mean_overlap_forming",
    "regime_reason", "run_dir", "error", *CODE_COLUMNS]
# The note on a row that --allow-mixed kept beside rows of this code's version.
CODE_NOTE = "made by another code version than its study's other rows (kept with --allow-mixed)"
# Parameters the angle is plotted against when a sweep varies them, with their axis labels.
PLOTTED = {"chain_length": "chain length M (beads)", "mu": "friction coefficient mu",
           "n_beads": "beads", "lift_speed": "lift speed (m/s)",
           "kn": "contact stiffness k_n (N/m)", "aspect_ratio": "aspect ratio H/D (target)",
           "tube_diameter_m": "tube diameter D (m)",
           "feed_beads": "beads per portion poured into the funnel"}


def case_dir(out_dir, case: HeapCase) -> Path:
    return Path(out_dir) / case_name(case)


def grid_values(case: HeapCase) -> dict:
    return {"protocol": case.protocol, "preset": case.preset.name,
            "chain_length": case.chain_length, "mu": case.mu, "n_beads": case.n_beads,
            "lift_speed": case.preset.lift_speed, "kn": case.preset.kn,
            "aspect_ratio": case.aspect_ratio, "base": case.base,
            "tube_diameter_m": case.tube_diameter, "feed_beads": case.feed_beads}


def grid_key(values: dict) -> tuple:
    """The grid values as a comparable key (floats to 6 digits, a missing value as "")."""
    def text(v):
        if v is None or (isinstance(v, float) and math.isnan(v)):
            return ""
        return f"{v:.6g}" if isinstance(v, numbers.Real) else str(v)
    return tuple(text(values.get(name)) for name in GRID_COLUMNS)


def _value(v):
    return None if isinstance(v, float) and math.isnan(v) else v


def collapse_ratio(row: dict):
    """lift_to_collapse_ratio of a lift row at a given tube diameter (its settled height is its
    settled H/D times D); None for other rows, whose settled height the row does not hold."""
    if (row.get("protocol") != "lift" or _value(row.get("tube_diameter_m")) is None
            or _value(row.get("settled_aspect_ratio")) is None):
        return None
    return lift_to_collapse_ratio(row["settled_aspect_ratio"] * row["tube_diameter_m"],
                                  row["lift_speed"])


def _flag(v):
    return None if v is None else str(v) == "True"


def known_records(table: pd.DataFrame) -> dict:
    """{grid key: {seed: record}} of the complete replicas in an earlier results table."""
    known = {}
    for _, row in table[(table["row"] == "replica") & table["regime"].isin(REGIMES)].iterrows():
        record = {name: _value(row.get(name)) for name in RECORD_FIELDS if name in row}
        spread = _value(row["sector_std_deg"])
        record.update(seed=int(row["seed"]), run_dir=row["run_dir"], flank_slope_std_deg=spread,
                      angle_std_deg=spread if row["regime"] == PILE else None,
                      **{name: _value(row.get(name)) for name in CODE_COLUMNS})
        record["clean"] = _flag(record["clean"])
        known.setdefault(grid_key(row), {})[record["seed"]] = record
    return known


def case_of_key(key: tuple, seed: int) -> HeapCase:
    """The case of a grid key (grid_key of a results.csv row) and a seed."""
    values = dict(zip(GRID_COLUMNS, key))

    def number(name, kind=float):
        return kind(float(values[name])) if values.get(name, "") != "" else None

    diameter = number("tube_diameter_m")      # with a tube, the beads give the H/D
    return make_case(values["protocol"], number("chain_length", int), number("mu"),
                     values["preset"], seed=seed, beads=number("n_beads", int),
                     lift_speed=number("lift_speed") if values["protocol"] == "lift" else None,
                     kn=number("kn"), aspect_ratio=None if diameter else number("aspect_ratio"),
                     base=values["base"] or None, tube_diameter=diameter,
                     feed_beads=number("feed_beads", int))


def other_versions(cases, out_dir, replicas, known: dict) -> dict:
    """The complete replicas that the sweep would keep and that this code would not make the
    same way: those whose recorded version (provenance) is not heap.expected_version of their
    case and seed, or that record none. They are looked for in the run folders of `cases`, in
    the rows of `cases` whose folders are gone, and in the rows of other cases that results.csv
    keeps (`known`). Returns {(case label, version in words): [seeds]} and the set of their
    (grid key, seed)."""
    found, keys = {}, set()

    def note(label, key, seed, version, case=None):
        try:
            expected = expected_version(case or case_of_key(key, seed))
        except UserError:                    # a row of a case that this code no longer makes
            expected = None
        if not same_version(version, expected):
            found.setdefault((label, describe(version)), []).append(int(seed))
            keys.add((key, int(seed)))

    grid = set()
    for case in cases:
        key = grid_key(grid_values(case))
        grid.add(key)
        for seed in replica_seeds(case, replicas):
            run_dir = replica_dir(case_dir(out_dir, case), seed)
            if run_dir.exists():
                note(case_name(case), key, seed, recorded_version(run_dir),
                     replace(case, seed=seed))
            elif seed in known.get(key, {}):
                note(case_name(case), key, seed, record_version(known[key][seed]),
                     replace(case, seed=seed))
    for key, records in known.items():
        if key not in grid:
            for seed, record in records.items():
                note(Path(record["run_dir"]).parent.name, key, seed, record_version(record))
    return found, keys


def refuse_other_versions(found: dict, out_dir):
    """The UserError of a sweep that holds replicas of other versions (other_versions), which
    names them by case and seed."""
    listed = "; ".join(f"{label} seed{'s' if len(seeds) > 1 else ''} "
                       f"{', '.join(map(str, sorted(seeds)))} ({version})"
                       for (label, version), seeds in sorted(found.items()))
    raise UserError(f"{out_dir} holds replicas that this code would not make the same way "
                    f"(another run or measure identity): {listed}. Rerun them (remove their "
                    "rows from results.csv and their run folders, or use another --out), or "
                    "give --allow-mixed to keep them beside this version's")


def run_sweep(cases, out_dir, replicas=3, nprocs=2, stream=None, runner=None,
              allow_mixed=False, processors=None, on_cases_complete=None) -> pd.DataFrame:
    """Run every replica of every case that is not complete yet, then collect the results.
    `runner` runs the heaps (heap_runners, slurm_array; default: one at a time on `nprocs`
    ranks), on the `processors` grids (processors.parse_processors; None: LIGGGHTS's).
    Replicas of another code version are refused unless allow_mixed (other_versions); then
    their rows get CODE_NOTE. on_cases_complete(table), if given, gets the rows of the cases
    complete so far each time a case's last heap ends here (as write_results takes them)."""
    out_dir = Path(out_dir)
    previous = (known_records(load_results(out_dir)) if (out_dir / "results.csv").is_file()
                else {})
    found, mixed = other_versions(cases, out_dir, replicas, previous)
    if found and not allow_mixed:
        refuse_other_versions(found, out_dir)
    sets = [(case, case_dir(out_dir, case), replicas, previous.get(grid_key(grid_values(case))))
            for case in cases]

    def table(summaries) -> pd.DataFrame:
        rows = [row for case, (_, folder, _, _), summary in zip(cases, sets, summaries)
                if summary is not None for row in case_rows(case, folder, summary, mixed)]
        return pd.DataFrame(rows, columns=RESULT_COLUMNS + (["code_note"] if mixed else []))

    summaries = run_replica_sets(
        sets, runner or LocalRunner(1, nprocs), stream, allow_mixed, processors,
        on_cases_complete and (lambda so_far: on_cases_complete(table(so_far))))
    return table(summaries)


def case_rows(case: HeapCase, folder, summary: dict, mixed: set) -> list:
    """The results.csv rows of one case's replica set: one per replica (a failed one too) and
    the aggregate. `mixed`: the (grid key, seed) of replicas kept of another code version."""
    grid = grid_values(case)
    key = grid_key(grid)
    kept_other = any((key, int(r["seed"])) in mixed for r in summary["replicas"])
    rows = []
    for record in summary["replicas"]:
        # the spread of the sectors' slopes, of any regime with fitted sectors
        row = {**record, **grid, "row": "replica",
               "sector_std_deg": record.get("flank_slope_std_deg")}
        row["angle_std_deg"] = None
        if (key, int(record["seed"])) in mixed:
            row["code_note"] = CODE_NOTE
        rows.append(row)
    for failure in summary["failed"]:
        rows.append({**grid, "row": "replica", "regime": "failed", **failure})
    a = summary["aggregate"]
    rows.append({**grid, "row": "aggregate", "regime": a["regime"],
                 "angle_of_repose_deg": a["angle_mean_deg"],
                 "angle_std_deg": a["angle_std_deg"], "angle_sem_deg": a["angle_sem_deg"],
                 "n_replicas": a["n_replicas"], "n_piles": a["n_piles"],
                 "pile_fraction": a["pile_fraction"], "height_ratio": a["height_ratio_mean"],
                 "settled_aspect_ratio": a["settled_aspect_ratio_mean"],
                 "regime_reason": a["uncertainty_note"], "run_dir": str(folder),
                 "error": f"{len(summary['failed'])} replica(s) failed"
                          if summary["failed"] else None,
                 "code_note": CODE_NOTE if kept_other else None,
                 **version_columns(summary["code"])})
    return rows


def write_results(results: pd.DataFrame, out_dir) -> pd.DataFrame:
    """Write out_dir/results.csv: `results` and the rows of an earlier results.csv there for
    cases that `results` does not hold (a study continued with other cases keeps them all, and
    the columns they have beyond RESULT_COLUMNS, such as a code_note); then draw the plots
    (draw_sweep_plots, which mark the cases of another version than this code). Every lift row
    at a tube diameter, kept ones included, gets its lift_to_collapse_ratio. Each file whole or
    not at all, under the folder's lock: two studies in one folder keep each other's rows.
    Returns the table."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with locked_folder(out_dir):
        return _merge_and_write(results, out_dir)


def _merge_and_write(results: pd.DataFrame, out_dir: Path) -> pd.DataFrame:
    if (out_dir / "results.csv").is_file():
        earlier = load_results(out_dir)
        new_cases = {grid_key(row) for _, row in results.iterrows()}
        kept = earlier[[grid_key(row) not in new_cases for _, row in earlier.iterrows()]]
        if not kept.empty:
            extra = [c for c in kept.columns if c not in RESULT_COLUMNS]
            results = pd.concat([kept.reindex(columns=RESULT_COLUMNS + extra), results],
                                ignore_index=True)
    results = results.assign(lift_to_collapse_ratio=[
        collapse_ratio(row) for row in results.to_dict("records")])
    with atomic_path(out_dir / "results.csv") as path:
        results.to_csv(path, index=False)
    draw_sweep_plots(results, out_dir)
    return results


def varied(results: pd.DataFrame) -> list:
    """The grid columns that take more than one value (a study older than a column has none)."""
    return [c for c in PLOTTED if c in results and results[c].nunique(dropna=True) > 1]


def varied_apart_from(results: pd.DataFrame, x: str) -> list:
    """The varied grid columns other than `x` that take more than one value at some value of
    `x`: those that make separate curves. A column that follows from `x` (the default preset's
    beads follow the chain length) makes none."""
    return [c for c in varied(results)
            if c != x and results.groupby(x)[c].nunique(dropna=True).max() > 1]


def of_other_versions(rows: pd.DataFrame) -> pd.Series:
    """Which rows are not known to be of their study's code version: those that record no run
    identity (made before identities were recorded) and those with a code_note (an earlier
    deck, or kept with --allow-mixed; see docs/validation.md)."""
    if "run_identity" in rows:
        other = rows["run_identity"].isna() | rows["run_identity"].eq(MIXED["run_identity"])
    else:
        other = pd.Series(True, index=rows.index)
    if "code_note" in rows:
        other |= rows["code_note"].fillna("").astype(str).str.strip() != ""
    return other


def draw_sweep_plots(results: pd.DataFrame, out_dir) -> list:
    """repose_vs_M.png (always), and repose_vs_<parameter>.png for each other parameter the
    sweep varies: the mean angle of each case that is a pile, +- its standard error over the
    pile replicas, one curve per combination of the other varied parameters. Cases not known
    to be of the study's version (of_other_versions) are drawn open. Returns the paths."""
    aggregates = results[results["row"] == "aggregate"]
    aggregates = aggregates.assign(other_version=of_other_versions(aggregates))
    others = varied_apart_from(aggregates, "chain_length")
    paths = [_plot_angle_against(aggregates, "chain_length", Path(out_dir) / "repose_vs_M.png")]
    for column in others:
        paths.append(_plot_angle_against(aggregates, column,
                                         Path(out_dir) / f"repose_vs_{column}.png"))
    return paths


def _plot_angle_against(aggregates, x, path) -> Path:
    from flexchain_tools.measure.figures import new_figure, save_png  # matplotlib when needed

    figure, axes = new_figure()
    piles = aggregates[aggregates["regime"] == PILE]
    curves = varied_apart_from(aggregates, x)
    groups = piles.groupby(curves, dropna=False) if curves else [((), piles)]
    for values, group in groups:
        values = values if isinstance(values, tuple) else (values,)
        label = ", ".join(f"{c} = {v:g}" for c, v in zip(curves, values)) or None
        group = group.sort_values(x)
        bars = axes.errorbar(group[x], group["angle_of_repose_deg"],
                             yerr=group["angle_sem_deg"].fillna(0.0), capsize=3, label=label)
        colour = bars.lines[0].get_color()
        for other, points in group.groupby("other_version"):
            axes.plot(points[x], points["angle_of_repose_deg"], "o", color=colour,
                      markerfacecolor="none" if other else colour)
        if "n_beads" in varied(aggregates) and "n_beads" not in curves + [x]:
            for _, point in group.iterrows():   # the beads follow x: name them at each point
                axes.annotate(f"{point['n_beads']:,.0f} beads",
                              (point[x], point["angle_of_repose_deg"]),
                              textcoords="offset points", xytext=(6, -12), fontsize=8)
    span = aggregates[x].max() / aggregates[x].min() if aggregates[x].min() > 0 else 1
    if x != "chain_length" and span >= 8:
        axes.set_xscale("log")
    axes.set_xlabel(PLOTTED[x])
    axes.set_ylabel("angle of repose (deg), mean +- standard error")
    notes = []
    left_out = aggregates[aggregates["regime"] != PILE]
    if not left_out.empty:
        name = "M" if x == "chain_length" else x
        cases = ", ".join(f"{name} = {row[x]:g} ({row['regime']})"
                          for _, row in left_out.iterrows())
        notes.append(f"not piles, left out: {cases}")
    if piles["other_version"].any():
        notes.append(f"open: {piles['other_version'].sum()} of another code version")
    if notes:
        axes.set_title("; ".join(notes), fontsize=9)
    if curves and not piles.empty:
        axes.legend(fontsize=8)
    figure.tight_layout()
    save_png(figure, path)
    return path
