"""A grid of heap cases: run the missing ones, collect results.csv, draw repose_vs_M.png."""
import json
import sys
from pathlib import Path

import pandas as pd

from flexchain_tools.atomic import atomic_path
from flexchain_tools.errors import UserError
from flexchain_tools.heap import HeapCase, run_heap

RESULT_COLUMNS = ["chain_length", "mu", "status", "angle_of_repose_deg", "angle_std_deg",
                  "height_m", "base_radius_m", "n_beads", "run_dir"]


def case_dir(out_dir: Path, case: HeapCase) -> Path:
    return Path(out_dir) / f"M{case.chain_length}_mu{case.mu:g}"


def run_sweep(cases, out_dir, nprocs=2, stream=sys.stderr) -> pd.DataFrame:
    """Run every case that has no summary.json yet (resuming a started one), then collect."""
    rows = []
    for case in cases:
        run_dir = case_dir(out_dir, case)
        summary_file = run_dir / "summary.json"
        if summary_file.is_file():
            print(f"flexchain sweep: {run_dir.name} is complete, skipped", file=stream)
            summary = json.loads(summary_file.read_text())
        else:
            print(f"flexchain sweep: running {run_dir.name}", file=stream)
            try:
                summary = run_heap(case, run_dir, nprocs=nprocs, resume=run_dir.exists())
            except UserError as error:
                print(f"flexchain sweep: {run_dir.name} failed: {error}", file=stream)
                rows.append({"chain_length": case.chain_length, "mu": case.mu,
                             "status": f"failed: {error}", "run_dir": str(run_dir)})
                continue
        outputs = summary["outputs"]
        rows.append({"chain_length": case.chain_length, "mu": case.mu,
                     "status": outputs.get("status", "ok"), "run_dir": str(run_dir),
                     **{k: outputs.get(k) for k in RESULT_COLUMNS[3:8]}})
    return pd.DataFrame(rows, columns=RESULT_COLUMNS)


def write_results(results: pd.DataFrame, out_dir: Path):
    """results.csv and repose_vs_M.png in out_dir, each written whole or not at all."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    with atomic_path(out_dir / "results.csv") as path:
        results.to_csv(path, index=False)
    figure, axes = plt.subplots(figsize=(5, 4))
    measured = results.dropna(subset=["angle_of_repose_deg"])
    for mu, group in measured.groupby("mu"):
        group = group.sort_values("chain_length")
        axes.errorbar(group["chain_length"], group["angle_of_repose_deg"],
                      yerr=group["angle_std_deg"], marker="o", capsize=3, label=f"mu = {mu:g}")
    axes.set_xlabel("chain length M (beads)")
    axes.set_ylabel("angle of repose (deg)")
    if not measured.empty:
        axes.legend()
    figure.tight_layout()
    with atomic_path(out_dir / "repose_vs_M.png") as path:
        figure.savefig(path, format="png", dpi=120)
    plt.close(figure)
