"""Micro-benchmark of the angle_style chain/flex loop.

100 zigzag chains of 24 beads (2,400 beads, 2,200 angles at 120 deg), no pair style, no bonds,
free flight at rest with a negligible k_theta (the beads do not move measurably, so the set of
active angles does not change). LIGGGHTS's "Bond time" (bonds + angles) is the angle loop alone here.
Variants, all run side by side in one invocation of this script:
  inactive   theta0 = 100 deg: every angle is above theta0 (geometry + early exit)
  active     theta0 = 140 deg: every angle gets a force (the model's case)
  damped     theta0 = 140 deg, damping 0.5: as active, plus the dashpot
  no-angles  the same beads without angle_style (the Bond time must be ~0: the baseline)

    PYTHONPATH=scripts .venv/bin/python benchmarks/chain_flex_loop.py [--steps 20000] [--repeat 3]
"""
import argparse
import re
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
sys.path.insert(0, str(ROOT / "tests"))

import flex_reference as ref  # noqa: E402
from flexchain_tools.running.liggghts import run_liggghts  # noqa: E402

N_CHAINS, N_BEADS, LINK = 100, 24, 0.0025

VARIANTS = {
    "inactive": "angle_coeff 1 1e-9 100",
    "active": "angle_coeff 1 1e-9 140",
    "damped": "angle_coeff 1 1e-9 140 damping 0.5",
    "no-angles": None,
}

DECK = """\
atom_style     hybrid granular molecular
atom_modify    map array sort 0 0
boundary       f f f
newton         off off
communicate    single cutoff 0.008 vel yes
units          si
{angle_style}
read_data      {data}
{coeff}
neighbor       0.001 bin
neigh_modify   delay 0 every 1000 check yes
timestep       1e-6
fix            integr all nve/sphere
thermo         {steps}
run            {steps}
"""


def zigzag_chains():
    """Positions and angles of N_CHAINS planar zigzag chains with 120 deg bends, 10 mm apart."""
    half = np.radians(60.0)   # each link at +-30 deg from the chain axis: theta = 120 deg
    x, angles = [], []
    for c in range(N_CHAINS):
        origin = np.array([0.0, (c % 10) * 0.01, (c // 10) * 0.01])
        for b in range(N_BEADS):
            offset = np.array([b * LINK * np.sin(half), (b % 2) * LINK * np.cos(half), 0.0])
            x.append(origin + offset)
        first = c * N_BEADS + 1
        angles += [(1, first + b, first + b + 1, first + b + 2) for b in range(N_BEADS - 2)]
    return np.array(x), angles


def bond_time(output):
    """(loop seconds, Bond seconds) from a LIGGGHTS run summary."""
    loop = float(re.search(r"^Loop time of (\S+)", output, re.MULTILINE).group(1))
    bond = float(re.search(r"^Bond\s+time \(%\) = (\S+)", output, re.MULTILINE).group(1))
    return loop, bond


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20000)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()

    x, angles = zigzag_chains()
    box = (-0.01, 0.11)
    results = {name: [] for name in VARIANTS}
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        ref.write_data(work / "data.with", x, angles, 1, box)
        ref.write_data(work / "data.without", x, [], 0, box)
        for _ in range(args.repeat):            # interleaved, so that load changes hit all alike
            for name, coeff in VARIANTS.items():
                deck = DECK.format(angle_style="angle_style chain/flex" if coeff else "",
                                   data="data.with" if coeff else "data.without",
                                   coeff=coeff or "", steps=args.steps)
                (work / "in.bench").write_text(deck)
                results[name].append(bond_time(run_liggghts(work / "in.bench", work)))

    n_angles = len(angles)
    print(f"{len(x)} beads, {n_angles} angles, {args.steps} steps, best of {args.repeat}")
    print(f"{'variant':10s} {'loop s':>8s} {'Bond s':>8s} {'ns/angle-step':>14s} {'ns/bead-step':>13s}")
    for name, runs in results.items():
        loop, bond = min(runs, key=lambda r: r[1])
        print(f"{name:10s} {loop:8.3f} {bond:8.3f} {1e9 * bond / (n_angles * args.steps):14.1f} "
              f"{1e9 * loop / (len(x) * args.steps):13.1f}")


if __name__ == "__main__":
    main()
