"""How close the progress line's ETA estimate came on recorded heaps (a lift's, running/lift_eta.py;
a pour's or a funnel's, running/rest_eta.py): the log of each run folder is fed to it line by
line, and at 10, 25, 50, 75 and 90% of the run the estimated total is compared with what the run
took.
- In steps (the default): at those shares of the run's steps, the steps done + the estimate of
  those left, over the steps the run took.
- In time (--time): at those shares of the run's loop time (the sum of the log's `Loop time`
  lines, so without LIGGGHTS's set-up between runs), the time so far + the ETA that the
  progress line gives (the steps left at the mean time per step so far), over the run's loop
  time. The log gives the time at the end of each LIGGGHTS run only (each lift chunk of a
  periodic restart, each check of the settle and the rest), so the shares are met at the first
  run's end past them.
A "-" is a share at which the progress line gave only its bound: a pour's or a funnel's material
was still flowing (running/rest_eta.py).
The folders must be complete runs (summary.json). A run made in one go has it all in log.liggghts;
of a run resumed from its settled column, --log names the log of the resumed part (e.g.
log.resume1.liggghts: the lift and the rest, counted from the lift's start).

    .venv/bin/python benchmarks/eta_accuracy.py [--time] [--log NAME] <run folder> [...]
"""
import argparse
import json
import re
import sys
from pathlib import Path

import pandas as pd

from flexchain_tools.measure.run_folder import RunFolder
from flexchain_tools.running.deck_runner import steps_estimate

FRACTIONS = (0.1, 0.25, 0.5, 0.75, 0.9)
_LOOP_TIME = re.compile(r"^Loop time of (\S+) on \d+ procs for \d+ steps")


def estimates(run_dir: Path, log_name: str = "log.liggghts") -> tuple:
    """What the estimate said while the run's log was written: (steps done, estimated steps
    left) at every thermo line, and (steps done, estimated steps left, loop time so far in s)
    at the end of every LIGGGHTS run."""
    run = RunFolder.open(run_dir)
    case = run.case["case"]
    prepared = run.case["prepared"]
    eta = steps_estimate(case["protocol"], run.variables, case["chain_length"],
                         prepared["max_steps"], prepared.get("geometry"))
    done, offset, last, elapsed, lines, run_ends = 0, 0, None, 0.0, [], []
    for line in (run.path / log_name).read_text(errors="replace").splitlines():
        row = eta.thermo.row
        eta.feed(line)
        loop = _LOOP_TIME.match(line)
        if loop:
            elapsed += float(loop.group(1))
            run_ends.append((done, eta.remaining(), elapsed))
            continue
        if eta.thermo.row is not row:       # the line was a thermo row (a new dict each)
            step = eta.thermo.step
            if last is not None and step < last:
                offset += last       # the experiment restarts the step count at 0
            last = step
            done = offset + step
            lines.append((done, eta.remaining()))
    return lines, run_ends


def shares_in_steps(lines) -> dict:
    """{share of the run: estimated total steps over the run's}, None where the progress line
    gave only its bound (no estimate)."""
    total = lines[-1][0]
    shares = {}
    for fraction in FRACTIONS:
        done, left = next(r for r in lines if r[0] >= fraction * total)
        shares[fraction] = None if left is None else (done + left) / total
    return shares


def shares_in_time(run_ends) -> dict:
    """{share of the loop time: estimated total time over the run's}, None as above."""
    total = run_ends[-1][2]
    shares = {}
    for fraction in FRACTIONS:
        done, left, elapsed = next(r for r in run_ends if r[2] >= fraction * total and r[0] > 0)
        shares[fraction] = None if left is None else (elapsed + elapsed / done * left) / total
    return shares


def accuracy(run_dir: Path, log_name: str = "log.liggghts", in_time: bool = False) -> dict:
    lines, run_ends = estimates(run_dir, log_name)
    outputs = json.loads((run_dir / "summary.json").read_text())["outputs"]
    row = {"run": f"{run_dir.parent.name}/{run_dir.name}", "regime": outputs["regime"],
           "flank_deg": outputs["flank_slope_deg"]}
    if in_time:
        row["loop_s"] = round(run_ends[-1][2])
        shares = shares_in_time(run_ends)
    else:
        row["steps"] = lines[-1][0]
        shares = shares_in_steps(lines)
    for fraction, share in shares.items():
        row[f"{fraction:.0%}"] = "-" if share is None else round(100 * (share - 1))
    return row


def main(argv) -> int:
    parser = argparse.ArgumentParser(description="How close the ETA came on recorded heaps.")
    parser.add_argument("--log", default="log.liggghts",
                        help="the log in each folder to replay (default log.liggghts)")
    parser.add_argument("--time", action="store_true",
                        help="compare the progress line's time ETA with the run's loop time "
                             "instead of the estimated steps with the steps")
    parser.add_argument("folders", nargs="+", type=Path, help="complete heap run folders")
    args = parser.parse_args(argv)
    table = pd.DataFrame([accuracy(folder, args.log, args.time) for folder in args.folders])
    measure = "time (loop time so far + ETA)" if args.time else "total steps"
    print(f"estimated {measure} over what the run took, minus 1, in %, at each share of the "
          f"run's {'loop time' if args.time else 'steps'}:")
    print(table.to_string(index=False))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
