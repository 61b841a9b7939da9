"""How close the lift's ETA estimate (running/lift_eta.py) came on recorded lifts: the log of each
run folder is fed to it line by line, and at 10, 25, 50, 75 and 90% of the run's steps the
estimated total (steps done + the estimate of those left) is compared with the steps the run took.
The folders must be complete runs (summary.json). A run made in one go has it all in log.liggghts;
of a run resumed from its settled column, --log names the log of the resumed part (e.g.
log.resume1.liggghts: the lift and the rest, counted from the lift's start).

    .venv/bin/python benchmarks/eta_accuracy.py [--log NAME] <lift run folder> [...]
"""
import argparse
import json
import sys
from pathlib import Path

import pandas as pd

from flexchain_tools.measure.run_folder import RunFolder
from flexchain_tools.running.lift_eta import LiftEta, lift_schedule

FRACTIONS = (0.1, 0.25, 0.5, 0.75, 0.9)


def estimates(run_dir: Path, log_name: str = "log.liggghts") -> list:
    """(steps done, estimated steps left) at every thermo line of the run's log."""
    run = RunFolder.open(run_dir)
    eta = LiftEta(lift_schedule(run.variables, run.case["case"]["chain_length"]))
    done, offset, last, out = 0, 0, None, []
    for line in (run.path / log_name).read_text(errors="replace").splitlines():
        eta.feed(line)
        fields = line.split()
        if eta.columns and len(fields) == len(eta.columns) and fields[0].isdigit():
            step = int(fields[0])
            if last is not None and step < last:
                offset += last       # the experiment restarts the step count at 0
            last = step
            done = offset + step
            out.append((done, eta.remaining()))
    return out


def accuracy(run_dir: Path, log_name: str = "log.liggghts") -> dict:
    rows = estimates(run_dir, log_name)
    total = rows[-1][0]
    outputs = json.loads((run_dir / "summary.json").read_text())["outputs"]
    row = {"run": f"{run_dir.parent.name}/{run_dir.name}", "regime": outputs["regime"],
           "flank_deg": outputs["flank_slope_deg"], "steps": total}
    for fraction in FRACTIONS:
        done, left = next(r for r in rows if r[0] >= fraction * total)
        row[f"{fraction:.0%}"] = round(100 * ((done + left) / total - 1))
    return row


def main(argv) -> int:
    parser = argparse.ArgumentParser(description="How close the lift's ETA came on recorded lifts.")
    parser.add_argument("--log", default="log.liggghts",
                        help="the log in each folder to replay (default log.liggghts)")
    parser.add_argument("folders", nargs="+", type=Path, help="complete lift run folders")
    args = parser.parse_args(argv)
    table = pd.DataFrame([accuracy(folder, args.log) for folder in args.folders])
    print("estimated total steps over the steps the run took, minus 1, in %, at each share "
          "of the run:")
    print(table.to_string(index=False))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
