"""How soon after a heap comes to rest does the decks' rest check stop the run?

Runs one heap case with the rest check disabled (rest_ke = 0, so the rest phase lasts its full
max_rest_time) and text dumps every --dump-time s, then compares two times, in seconds after
the lift starts:
  t_rest   the heap is at rest: from this dump on, at most --movers (a share of the beads) moved
           more than --tolerance (m) within the --window (s) before any later dump. A few beads
           rattle at the surface of a heap at rest (bouncing in place, a few 1e-11 J per bead
           of kinetic energy): the share leaves them out;
  t_check  the rest check would have stopped the run: the end of the second of two consecutive
           checks (every check_time s) with a kinetic energy per bead below rest_ke.
t_check - t_rest is the check's latency (negative: it stops before the heap is at rest). The
report also gives the angle of repose at the dump nearest t_check and at the end of the run.

    .venv/bin/python benchmarks/rest_check.py --chain-length 12 --preset default --out runs/rest-M12
"""
import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))

from flexchain_tools.measure.dump import read_snapshot  # noqa: E402
from flexchain_tools.measure.repose import measure_heap  # noqa: E402
from flexchain_tools.model.heap_case import HeapCase  # noqa: E402
from flexchain_tools.model.model_settings import read_model_settings  # noqa: E402
from flexchain_tools.model.presets import PRESETS  # noqa: E402
from flexchain_tools.running.deck_runner import run_deck  # noqa: E402
from flexchain_tools.running.heap import create_run_folder  # noqa: E402
from flexchain_tools.running.liggghts import thermo_tables  # noqa: E402

OUTPUT_SETTINGS = read_model_settings(Path(__file__).resolve().parents[1] / "inputs" / "heap_output.in")


def check_stop_time(log: str, dt: float, check_time: float, rest_ke: float):
    """The time at which the rest check would stop the rest phase of `log` (None: never)."""
    rest = log[log.index("flexchain: rest at most"):]
    rows = np.concatenate([t[["Step", "ke_per_b"]].to_numpy() for t in thermo_tables(rest)
                           if len(t)])
    steps, first = np.unique(rows[:, 0], return_index=True)   # runs share their boundary step
    ke = rows[first, 1]
    at_check = (steps - steps[0]) % round(check_time / dt) == 0
    checks_step, checks_ke = steps[at_check][1:], ke[at_check][1:]
    below = checks_ke < rest_ke
    fired = np.flatnonzero(below[1:] & below[:-1])
    return float(checks_step[fired[0] + 1] * dt) if fired.size else None


def rest_time(run_dir: Path, dt: float, window: float, tolerance: float, movers: float):
    """The first dump time from which the heap stays at rest (see the module's docstring)."""
    dumps = sorted((run_dir / "dump").glob("heap.*.dump"), key=lambda p: int(p.suffixes[0][1:]))
    times, positions = [], []
    for path in dumps:
        snapshot = read_snapshot(path)
        times.append(snapshot.step * dt)
        positions.append(snapshot.atoms[["x", "y", "z"]].to_numpy())
    times = np.array(times)
    moving = []
    for k, t in enumerate(times):
        before = np.flatnonzero(times <= t - window + 1e-9)
        if before.size == 0:
            moving.append(True)
            continue
        shift = np.linalg.norm(positions[k] - positions[before[-1]], axis=1)
        moving.append((shift > tolerance).mean() > movers)
    moving = np.array(moving)
    last_moving = np.flatnonzero(moving)
    rest_from = last_moving[-1] + 1 if last_moving.size else 0
    return (float(times[rest_from]) if rest_from < len(times) else None), times, dumps


def angle_at(dump: Path):
    measurement = measure_heap(read_snapshot(dump).atoms, base_z=0.0)
    return measurement.angle_deg


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--chain-length", "-M", type=int, default=12)
    parser.add_argument("--mu", type=float, default=0.3)
    parser.add_argument("--preset", choices=sorted(PRESETS), default="default")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--np", type=int, default=2, dest="nprocs")
    parser.add_argument("--dump-time", type=float, default=0.01, help="s between dumps")
    parser.add_argument("--tolerance", type=float, default=2e-4,
                        help="m: a bead that moved this far within the window is moving (0.1 d)")
    parser.add_argument("--window", type=float, default=0.05, help="s (default 0.05)")
    parser.add_argument("--movers", type=float, default=0.005,
                        help="share of the beads allowed to move in a heap at rest (0.5%%)")
    parser.add_argument("--analyse-only", action="store_true",
                        help="only analyse the run already in --out")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    case = HeapCase("lift", args.chain_length, args.mu, PRESETS[args.preset], args.seed)
    if not args.analyse_only:
        prepared = create_run_folder(case, args.out)
        variables = {**prepared["variables"], "rest_ke": 0.0, "dump_time": args.dump_time}
        ok, result = run_deck(case, args.out, variables, args.nprocs, "log.liggghts",
                              prepared["max_steps"])
        if not ok:
            sys.exit(f"rest_check: {result}")
    dt = case.preset.dt
    log = (args.out / "log.liggghts").read_text()
    t_check = check_stop_time(log, dt, OUTPUT_SETTINGS["check_time"], OUTPUT_SETTINGS["rest_ke"])
    t_rest, times, dumps = rest_time(args.out, dt, args.window, args.tolerance, args.movers)
    at_check = dumps[int(np.argmin(np.abs(times - t_check)))] if t_check is not None else None
    report = {"case": f"M={args.chain_length} mu={args.mu} {args.preset} seed {args.seed}",
              "t_rest_s": t_rest, "t_check_s": t_check,
              "latency_s": None if None in (t_rest, t_check) else round(t_check - t_rest, 4),
              "angle_at_check_deg": angle_at(at_check) if at_check else None,
              "angle_at_end_deg": angle_at(dumps[-1]), "end_s": float(times[-1]),
              "window_s": args.window, "tolerance_m": args.tolerance, "movers": args.movers}
    (args.out / "rest_check.json").write_text(json.dumps(report, indent=2) + "\n")
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
