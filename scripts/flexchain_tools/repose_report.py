"""Measure the heap in a dump and write the report files: profile.csv, heap.png, repose.json."""
import json
from pathlib import Path

from flexchain_tools.atomic import atomic_path, write_text_atomic
from flexchain_tools.dump import read_snapshot
from flexchain_tools.errors import UserError
from flexchain_tools.repose import HeapCriteria, measure_heap
from flexchain_tools.rough_base import BASE_MOLECULE


def analyse_dump(dump, out_dir=None, step=None, types=None, min_z=None, centre=None,
                 base_z=None, criteria=HeapCriteria(), settled_height=None) -> dict:
    """The regime and angle-of-repose result of one snapshot (the last by default) of a dump.

    types keeps only those atom types; min_z keeps only beads whose centre is above it (e.g. the
    beads on a pour's disk, not those that fell off it); settled_height (m), the height of the
    column the heap came from, gives the height ratio. Writes the report files into out_dir
    (default: the dump's folder), each complete or not at all."""
    dump = Path(dump)
    snapshot = read_snapshot(dump, step)
    frame = snapshot.atoms
    if "mol" in frame.columns:   # the fixed beads of a rough base are no part of the heap
        frame = frame[frame["mol"] != BASE_MOLECULE]
    selection = []
    if types:
        if "type" not in frame.columns:
            raise UserError(f"{dump} has no type column, so --types cannot select beads")
        frame = frame[frame["type"].isin(types)]
        selection.append(f"of type {' '.join(map(str, types))}")
    if min_z is not None:
        frame = frame[frame["z"] > min_z]
        selection.append(f"above z = {min_z} m")
    if frame.empty:
        raise UserError(f"{dump}: step {snapshot.step} holds no beads {' '.join(selection)}")
    measurement = measure_heap(frame, centre=centre, base_z=base_z, criteria=criteria,
                               settled_height=settled_height)
    out_dir = Path(out_dir) if out_dir else dump.resolve().parent
    result = {"dump": str(dump), "step": snapshot.step, **measurement.to_dict()}
    with atomic_path(out_dir / "profile.csv") as temporary:
        measurement.profile.to_csv(temporary, index=False)
    from flexchain_tools.heap_plot import plot_heap   # matplotlib only when it is needed
    plot_heap(frame, measurement, out_dir / "heap.png", title=f"{dump.name}, step {snapshot.step}")
    write_text_atomic(out_dir / "repose.json", json.dumps(result, indent=2) + "\n")
    return result
