"""Measure the heap in a dump and write the report files: profile.csv, heap.png, repose.json."""
import json
from pathlib import Path

from flexchain_tools.core.atomic import atomic_path, write_text_atomic
from flexchain_tools.core.errors import UserError
from flexchain_tools.measure.dump import read_snapshot
from flexchain_tools.measure.repose import HeapCriteria, measure_heap
from flexchain_tools.model.rough_base import BASE_MOLECULE


def analyse_dump(dump, out_dir=None, step=None, types=None, centre=None, base_z=None,
                 criteria=HeapCriteria(), settled_height=None, disk_radius=None,
                 lost_below_z=None, held_above_z=None) -> dict:
    """The regime and angle-of-repose result of one snapshot (the last by default) of a dump.

    types keeps only those atom types; settled_height (m), the height of the column the heap
    came from, gives the height ratio. disk_radius (m) is the radius of a finite base centred on
    x = y = 0: the heap's footprint must keep clear of its edge. Beads whose centre lies below
    lost_below_z (m) fell over that edge: they are counted as lost and are no part of the heap.
    Beads whose centre lies above held_above_z (m) are held in a funnel (its tip is there): they
    are counted (n_beads_held) and are no part of the heap.
    Writes the report files into out_dir (default: the dump's folder), each complete or not at
    all."""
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
    n_lost = None
    if lost_below_z is not None:
        on_base = frame["z"] >= lost_below_z
        n_lost = int((~on_base).sum())
        frame = frame[on_base]
        selection.append(f"above z = {lost_below_z} m")
    held = {}
    if held_above_z is not None:
        in_funnel = frame["z"] > held_above_z
        held = {"n_beads_held": int(in_funnel.sum())}
        frame = frame[~in_funnel]
        selection.append(f"below z = {held_above_z} m")
    if frame.empty:
        raise UserError(f"{dump}: step {snapshot.step} holds no beads {' '.join(selection)}")
    measurement = measure_heap(frame, centre=centre, base_z=base_z, criteria=criteria,
                               settled_height=settled_height, disk_radius=disk_radius,
                               n_lost=n_lost)
    out_dir = Path(out_dir) if out_dir else dump.resolve().parent
    result = {"dump": str(dump), "step": snapshot.step, **measurement.to_dict(),
              "fixed_base": criteria.fixed_base, **held}
    with atomic_path(out_dir / "profile.csv") as temporary:
        measurement.profile.to_csv(temporary, index=False)
    from flexchain_tools.measure.heap_plot import plot_heap   # matplotlib only when it is needed
    plot_heap(frame, measurement, out_dir / "heap.png", title=f"{dump.name}, step {snapshot.step}")
    write_text_atomic(out_dir / "repose.json", json.dumps(result, indent=2) + "\n")
    return result
