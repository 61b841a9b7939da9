"""The settled column of the lift deck: its height, packing fraction and cost, per chain seed.

Runs the lift case of `--repo` (a checkout of flexchain with build/liggghts; default: this one)
until the lift starts, reads the settled column's top from the deck's "lift by" line (c_zmax +
d0, i.e. the highest bead top + r), and stops. Comparing two checkouts, e.g. a stiff settle
against the soft one, on the same seeds tells whether they reach the same settled state.

    .venv/bin/python benchmarks/settle_state.py --repo ../baseline -M 12 --seeds 1 2 3 \
        --out runs/settle-baseline
"""
import argparse
import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path


def settle(repo: Path, out: Path, chain_length: int, preset: str, seed: int, nprocs: int) -> dict:
    sys.path.insert(0, str(repo / "scripts"))
    from flexchain_tools.core.checkout import INPUTS
    from flexchain_tools.running.heap import create_run_folder
    from flexchain_tools.model.heap_case import HeapCase
    from flexchain_tools.model.presets import PRESETS
    from flexchain_tools.model.chain_builder import bead_volume
    from flexchain_tools.running.liggghts import liggghts_command
    from flexchain_tools.model.model_settings import read_model_settings
    try:
        from flexchain_tools.running.run_log import run_loops
    except ImportError:    # a checkout from before run_log.py
        from flexchain_tools.running.liggghts import run_loops

    case = HeapCase("lift", chain_length, 0.3, PRESETS[preset], seed)
    prepared = create_run_folder(case, out)
    command = liggghts_command(INPUTS / "in.heap_lift", nprocs, prepared["variables"])
    started = time.monotonic()
    process = subprocess.Popen(command, cwd=out, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                               text=True, start_new_session=True)
    output = []
    for line in process.stdout:
        output.append(line)
        if line.startswith("flexchain: lift by"):
            break
    elapsed = time.monotonic() - started
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    text = "".join(output)
    match = re.search(r"^flexchain: lift by (\S+) m", text, re.MULTILINE)
    if not match:
        raise SystemExit(f"settle_state: no lift in {out}/log.liggghts:\n{text[-2000:]}")
    d0 = read_model_settings()["d0"]
    height = float(match.group(1))          # c_zmax + d0 = highest bead top + d0/2
    top = height - d0 / 2
    radius = float(prepared["variables"]["cylinder_radius"])
    volume = prepared["n_beads"] * bead_volume(d0)
    return {"repo": str(repo), "chain_length": chain_length, "seed": seed,
            "settled_top_m": top, "aspect_ratio": top / (2 * radius),
            "packing_fraction": volume / (math.pi * radius**2 * top),
            "settle_steps": sum(steps for _, _, steps, _ in run_loops(text)),
            "settle_wall_s": round(elapsed, 1)}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repo", type=Path, default=Path(__file__).resolve().parents[1])
    parser.add_argument("--chain-length", "-M", type=int, default=12)
    parser.add_argument("--preset", default="default")
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    parser.add_argument("--np", type=int, default=2, dest="nprocs")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    rows = [settle(args.repo.resolve(), args.out / f"M{args.chain_length}-seed{seed}",
                   args.chain_length, args.preset, seed, args.nprocs) for seed in args.seeds]
    print(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
