"""Where a heap run's steps and time go, phase by phase, from its LIGGGHTS log.

Each phase of the heap decks opens with a "flexchain: <phase> ..." line (settle, relax, lift,
rest, pour); every `run` after it belongs to it. Prints one row per phase: steps, their share of
all steps, the summed loop time, bead-steps per second, and the Pair/Bond/Neigh/Comm/Output/Other
seconds where the runs print their timing breakdown (the lift's segments do; the runs of the
rest check use `post no` unless the deck gets -var run_post yes). With the run's summary.json it
also prints what lies outside the loops: LIGGGHTS's wall time minus the summed loop time, i.e.
start-up, the set-up of each `run` (the rest checks run one per check) and the restarts written
between runs. The dumps and periodic restarts written during a run are its Output section.

    .venv/bin/python benchmarks/heap_phases.py runs/heap-lift-M12-mu0.3-default
"""
import argparse
import json
import re
import sys
from pathlib import Path

import pandas as pd

_MARK = re.compile(r"^flexchain: (\w+) ", re.MULTILINE)
_LOOP = re.compile(r"^Loop time of (\S+) on \d+ procs for (\d+) steps with (\d+) atoms",
                   re.MULTILINE)
_SECTION = re.compile(r"^(Pair|Bond|Neigh|Comm|Outpt|Other) +time \(%\) = (\S+) \(", re.MULTILINE)
SECTIONS = {"Pair": "pair_s", "Bond": "bond_s", "Neigh": "neigh_s", "Comm": "comm_s",
            "Outpt": "output_s", "Other": "other_s"}


def phase_table(log_text: str) -> pd.DataFrame:
    marks = [(m.start(), m.group(1)) for m in _MARK.finditer(log_text)]
    rows = []
    for loop in _LOOP.finditer(log_text):
        before = [name for start, name in marks if start < loop.start()]
        phase = before[-1] if before else "setup"
        # the breakdown, if printed, lies between this loop line and the next command's output
        tail = log_text[loop.end():loop.end() + 600]
        sections = {SECTIONS[name]: float(value) for name, value in _SECTION.findall(tail)}
        rows.append({"phase": phase, "loop_s": float(loop.group(1)),
                     "steps": int(loop.group(2)), "atoms": int(loop.group(3)), **sections})
    loops = pd.DataFrame(rows)
    loops["bead_steps"] = loops["steps"] * loops["atoms"]
    columns = ["steps", "loop_s", "bead_steps", *[c for c in SECTIONS.values() if c in loops]]
    table = loops.groupby("phase", sort=False)[columns].sum(min_count=1)
    table.insert(1, "share_of_steps", table["steps"] / table["steps"].sum())
    table["bead_steps_per_s"] = table["bead_steps"] / table["loop_s"]
    return table.drop(columns="bead_steps")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path)
    args = parser.parse_args()
    logs = sorted(args.run_dir.glob("log*.liggghts"))
    if not logs:
        sys.exit(f"heap_phases: no log*.liggghts in {args.run_dir}")
    table = phase_table("".join(log.read_text(errors="replace") for log in logs))
    pd.set_option("display.width", 160)
    print(table.to_string(float_format=lambda x: f"{x:.4g}"))
    summary = args.run_dir / "summary.json"
    if summary.is_file():
        wall = json.loads(summary.read_text())["timings"]["liggghts_s"]
        loops = table["loop_s"].sum()
        output = table["output_s"].sum() if "output_s" in table else float("nan")
        print(f"LIGGGHTS {wall:.2f} s, loops {loops:.2f} s: outside the loops "
              f"{wall - loops:.2f} s ({(wall - loops) / loops:.1%} of the loops), "
              f"Output section {output:.2f} s ({output / loops:.1%})")


if __name__ == "__main__":
    main()
