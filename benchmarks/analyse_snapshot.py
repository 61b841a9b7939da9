"""Benchmark: `flexchain analyse` of one snapshot of 40,000 beads: wall time and peak memory.

Run from the repository root (on a quiet machine, for the time):
    .venv/bin/python benchmarks/analyse_snapshot.py [--beads 40000] [--repeat 3] [--keep DIR]
It writes a synthetic run folder: chains of 12 from the chain builder (40,008 beads), squeezed
towards the axis so that beads touch (1.6 frictional contacts per bead; the quick heap at rest
has 2.1), with the bead and links dumps of the decks' layout. Each repeat is the command line
in a fresh process (imports, reading, statistics, heap measurement, tables and plots) under
peak_memory, which gives the largest resident set. Prints a Markdown row per repeat for BENCHMARKS.md.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "scripts"))

from flexchain_tools.model.chain_builder import Cylinder, build_chains  # noqa: E402
from flexchain_tools.model.model_settings import MODEL_SETTINGS  # noqa: E402

SQUEEZE = 0.8      # positions scaled by this about the axis: packing 0.3 -> 0.59, beads touch
DT = 8e-7


def write_run_folder(folder: Path, n_beads: int, chain_length=12):
    chains = build_chains(-(-n_beads // chain_length), chain_length, Cylinder(0.04, 0.3),
                          packing=0.3, seed=1)
    xyz = chains.positions.reshape(-1, 3) * SQUEEZE
    xyz[:, 2] += 1e-3 - xyz[:, 2].min()
    n = len(xyz)
    ids = np.arange(1, n + 1)
    mol = chains.molecule_ids()
    box = "ITEM: BOX BOUNDS ff ff ff\n-0.05 0.05\n-0.05 0.05\n0 0.3\n"
    (folder / "dump").mkdir(parents=True)
    (folder / "links").mkdir()
    beads = np.column_stack([ids, mol, np.ones(n), xyz, np.zeros((n, 3)), np.full(n, 1e-3),
                             np.zeros((n, 3))])
    with open(folder / "dump" / "heap.0.dump", "w") as out:
        out.write(f"ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n{n}\n{box}ITEM: ATOMS id mol "
                  "type x y z vx vy vz radius fx fy fz\n")
        np.savetxt(out, beads, fmt="%d %d %d %.10g %.10g %.10g %g %g %g %g %g %g %g")
    bonds = chains.bonds()
    dist = np.linalg.norm(xyz[bonds[:, 0] - 1] - xyz[bonds[:, 1] - 1], axis=1)
    links = np.column_stack([bonds, np.ones(len(bonds)), dist, np.zeros(len(bonds)),
                             -1e-3 * (dist > 3e-3)])
    with open(folder / "links" / "links.0.dump", "w") as out:
        out.write(f"ITEM: TIMESTEP\n0\nITEM: NUMBER OF LINKS\n{len(bonds)}\n{box}ITEM: LINKS "
                  "c_link_atoms[1] c_link_atoms[2] c_link_atoms[3] c_links[1] c_links[2] "
                  "c_links[3]\n")
        np.savetxt(out, links, fmt="%d %d %d %.10g %g %g")
    case = {"case": {"protocol": "lift", "chain_length": chain_length},
            "prepared": {"variables": {"settings": str(MODEL_SETTINGS), "dt": str(DT)}}}
    (folder / "case.json").write_text(json.dumps(case))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--beads", type=int, default=40_000)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--keep", type=Path, help="write the run folder here and keep it")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as scratch:
        folder = args.keep or Path(scratch) / "run"
        write_run_folder(folder, args.beads)
        env = dict(os.environ, PYTHONPATH=str(REPO / "scripts"))
        print(f"load average before: {os.getloadavg()[0]:.2f}, {os.cpu_count()} cores")
        print("| beads | contacts per bead | wall time (s) | peak RSS (MB) |")
        print("|---|---|---|---|")
        for repeat in range(args.repeat):
            peak = Path(scratch) / f"peak{repeat}"
            command = [sys.executable, "-m", "flexchain_tools.benchmark.peak_memory", str(peak),
                       sys.executable, "-m", "flexchain_tools", "analyse", str(folder),
                       "--out", str(Path(scratch) / f"analysis{repeat}")]
            start = time.perf_counter()
            subprocess.run(command, env=env, check=True, capture_output=True)
            wall = time.perf_counter() - start
            summary = (Path(scratch) / f"analysis{repeat}" / "analysis.csv").read_text()
            header, row = summary.splitlines()[:2]
            z_nc = float(dict(zip(header.split(","), row.split(",")))["z_nc_mean"])
            print(f"| {args.beads} | {z_nc:.2f} | {wall:.2f} | "
                  f"{int(peak.read_text()) / 1024:.0f} |")


if __name__ == "__main__":
    main()
