"""Benchmark: time `flexchain build-chains` for 100,000 beads at several chain lengths.

Run from the repository root:
    PYTHONPATH=scripts .venv/bin/python benchmarks/chain_builder.py [--repeat 2] [--beads 100000]
        [--cylinder R H] [--packing 0.15]
Each run is the command line itself in a fresh process (imports, growth, writing the data file);
it prints a Markdown table for BENCHMARKS.md.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--beads", type=int, default=100_000)
    parser.add_argument("--chain-lengths", type=int, nargs="+", default=[1, 12, 24])
    parser.add_argument("--repeat", type=int, default=2)
    # 100,000 beads at the default packing 0.15 fill 0.089 m of a 0.1 m radius cylinder
    parser.add_argument("--cylinder", type=float, nargs=2, default=[0.1, 0.15])
    # heap and bench ask for 0.3 (chain_builder.BUILD_PACKING)
    parser.add_argument("--packing", type=float, default=0.15)
    args = parser.parse_args()
    env = dict(os.environ, PYTHONPATH=str(REPO / "scripts"))
    print(f"load average before: {os.getloadavg()[0]:.2f}, {os.cpu_count()} cores")
    print("| M | beads | command wall time (s) | build + write (s) | fill height (m) | packing |")
    print("|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as folder:
        for m in args.chain_lengths:
            for repeat in range(args.repeat):
                output = Path(folder) / f"m{m}_{repeat}.data"
                command = [sys.executable, "-m", "flexchain_tools", "build-chains", "-M", str(m),
                           "--beads", str(args.beads), "--cylinder", *map(str, args.cylinder),
                           "--packing", str(args.packing),
                           "--seed", str(repeat + 1), "-o", str(output)]
                start = time.perf_counter()
                result = subprocess.run(command, env=env, check=True, capture_output=True,
                                        text=True)
                wall = time.perf_counter() - start
                info = json.loads(result.stdout)
                print(f"| {m} | {info['beads']} | {wall:.1f} | {info['seconds']:.1f} | "
                      f"{info['fill_height_m']:.4f} | {info['packing']:.3f} |", flush=True)
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
