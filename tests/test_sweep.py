"""`scripts/flexchain sweep`: complete cases are skipped, results.csv and repose_vs_M.png collected.

The cases here are complete folders made by the test (summary.json present), so no LIGGGHTS run
is needed; test_heap.py runs a real case end to end."""
import json
import os
import subprocess
import sys

import pandas as pd

from flexchain_tools.heap import PRESETS, HeapCase
from flexchain_tools.liggghts import REPO_ROOT
from flexchain_tools.sweep import case_dir

ANGLES = {(1, 0.3): 25.0, (12, 0.3): 41.0, (1, 0.5): 31.0, (12, 0.5): 48.5}


def complete_case(out, chain_length, mu, angle):
    case = HeapCase("lift", chain_length, mu, PRESETS["quick"])
    folder = case_dir(out, case)
    folder.mkdir(parents=True)
    outputs = {"status": "heap", "angle_of_repose_deg": angle, "angle_std_deg": 2.0,
               "height_m": 0.02, "base_radius_m": 0.03, "n_beads": 720}
    (folder / "summary.json").write_text(json.dumps({"status": "complete", "outputs": outputs}))
    return folder


def test_sweep_skips_complete_cases_and_collects_them(tmp_path):
    out = tmp_path / "sweep"
    for (m, mu), angle in ANGLES.items():
        complete_case(out, m, mu, angle)
    result = subprocess.run(
        [sys.executable, "-m", "flexchain_tools", "sweep", "--preset", "quick",
         "--chain-length", "1", "12", "--mu", "0.3", "0.5", "--out", str(out)],
        cwd=REPO_ROOT, capture_output=True, text=True, timeout=120,
        env={**os.environ, "PYTHONPATH": str(REPO_ROOT / "scripts")})
    assert result.returncode == 0, result.stderr
    assert result.stderr.count("is complete, skipped") == 4
    results = pd.read_csv(out / "results.csv")
    assert len(results) == 4
    for (m, mu), angle in ANGLES.items():
        row = results[(results["chain_length"] == m) & (results["mu"] == mu)]
        assert row["angle_of_repose_deg"].item() == angle
    png = (out / "repose_vs_M.png").read_bytes()
    assert png.startswith(b"\x89PNG") and len(png) > 5000
