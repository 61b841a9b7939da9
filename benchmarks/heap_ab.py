"""The same heap command in two checkouts of flexchain, side by side, interleaved A B B A ...

Each run is `<checkout>/.venv/bin/python -m flexchain_tools heap <options> --out <dir>` with
that checkout's package, decks and build/liggghts, in a fresh folder. Prints one row per run
(wall time of the command, LIGGGHTS's own time, steps, bead-steps/s, the measured heap) and the
medians per checkout. The machine must be otherwise idle.

    .venv/bin/python benchmarks/heap_ab.py --a ../baseline --b . --repeats 2 \
        --b-options "--aspect-ratio 1.014" --out runs/ab-default \
        -- --preset default --chain-length 12 --mu 0.3 --np 2

(--a-options / --b-options add options for one checkout only, e.g. one that the other lacks.)
"""
import argparse
import json
import os
import shlex
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd


def run_once(checkout: Path, options: list, out: Path) -> dict:
    python = checkout / ".venv" / "bin" / "python"
    env = {**os.environ, "PYTHONPATH": str(checkout / "scripts")}
    started = time.monotonic()
    result = subprocess.run([str(python), "-m", "flexchain_tools", "heap", *options,
                             "--out", str(out)], cwd=checkout, env=env, capture_output=True,
                            text=True)
    wall = time.monotonic() - started
    if result.returncode != 0:
        sys.exit(f"heap_ab: {checkout} failed:\n{result.stderr[-3000:]}")
    summary = json.loads((out / "summary.json").read_text())
    outputs, timings = summary["outputs"], summary["timings"]
    return {"checkout": str(checkout), "wall_s": round(wall, 1),
            "liggghts_s": timings["liggghts_s"], "steps": timings["steps"],
            "bead_steps_per_s": timings["bead_steps_per_s"],
            "regime": outputs.get("regime", outputs.get("status")),
            "angle_deg": outputs.get("angle_of_repose_deg"),
            "height_mm": 1e3 * outputs["height_m"], "plateau_ratio": outputs.get("plateau_ratio")}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--a", type=Path, required=True, help="first checkout")
    parser.add_argument("--b", type=Path, required=True, help="second checkout")
    parser.add_argument("--a-options", default="", help="options for the first checkout only")
    parser.add_argument("--b-options", default="", help="options for the second checkout only")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("options", nargs=argparse.REMAINDER,
                        help="-- then the options of `flexchain heap`")
    args = parser.parse_args()
    options = [o for o in args.options if o != "--"]
    args.out.mkdir(parents=True, exist_ok=False)
    checkouts = {"A": (args.a.resolve(), shlex.split(args.a_options)),
                 "B": (args.b.resolve(), shlex.split(args.b_options))}
    rows = []
    for repeat in range(args.repeats):
        for label in ("AB" if repeat % 2 == 0 else "BA"):
            checkout, extra = checkouts[label]
            row = run_once(checkout, options + extra, args.out / f"{label}{repeat}")
            rows.append({"run": f"{label}{repeat}", **row})
            print(json.dumps(rows[-1]), flush=True)
    table = pd.DataFrame(rows)
    table.to_csv(args.out / "runs.csv", index=False)
    print(table.to_string(index=False))
    print(table.groupby("checkout")[["wall_s", "liggghts_s", "steps", "bead_steps_per_s"]]
          .median().to_string())


if __name__ == "__main__":
    main()
