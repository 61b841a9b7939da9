"""The heap workflow: build chains, write the walls, run a heap deck under mpirun, measure.

A run folder holds everything of one case:
  case.json            the case, the deck variables and the code version of the run it
                       prepares (provenance.py: its run and measure identities), written
                       before the run
  chains.data, *.stl   the built chains and the wall meshes
  log.liggghts         LIGGGHTS's log; a resumed run writes log.resume<k>.liggghts
  dump/ vtk/ links/ restart/, final.dump, final.restart   what the deck writes
  profile.csv, heap.png  the angle-of-repose measurement
  chains.pvd, vtp/     the chains for ParaView (paraview.py)
  summary.json         written last and atomically: its presence means the case is complete;
                       its `code` is the version that made the heap
  run.lock             held while a run writes the folder: one run at a time (run_lock.py)
"""
import functools
import json
import math
import re
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Optional

from flexchain_tools.core.atomic import write_text_atomic
from flexchain_tools.core.checkout import INPUTS
from flexchain_tools.core.errors import UserError
from flexchain_tools.measure.overlap import overlap_outputs, plate_radius_of
from flexchain_tools.measure.repose_report import analyse_dump
from flexchain_tools.model.chain_builder import bead_volume
from flexchain_tools.model.heap_case import HeapCase, PourGeometry, case_record
from flexchain_tools.model.presets import bead_diameter
from flexchain_tools.running.deck_runner import (deck_of, liggghts_version, loop_state,
                                                 next_log_name, restart_step, resume_points,
                                                 run_deck)
from flexchain_tools.running.heap_prepare import prepare
from flexchain_tools.running.processors import deck_variables, processors_options
from flexchain_tools.running.provenance import MIXED, code_version, describe, same_version
from flexchain_tools.running.run_lock import LOCK_NAME, RunLock
from flexchain_tools.running.run_log import run_loops


SETTLED_LINE = re.compile(r"^flexchain: settled column height (\S+) m, aspect ratio H/D (\S+)",
                          re.MULTILINE)
# The funnel deck's last line about its funnel (inputs/in.heap_funnel).
FUNNEL_LINE = re.compile(r"^flexchain: funnel (empty|jammed|not empty) at step (\d+) "
                         r"\(t = (\S+) s\): (\d+) beads in the hopper and funnel, tip at (\S+) m, "
                         r"risen by (\S+) m", re.MULTILINE)
# The fed funnel's line after it (inputs/in.heap_funnel, --feed-beads).
FED_LINE = re.compile(r"^flexchain: fed funnel: (\d+) of (\d+) chains poured, (\d+) beads not "
                      r"poured", re.MULTILINE)


def _last_line(run_dir: Path, pattern) -> Optional[tuple]:
    """The groups of the last line that `pattern` finds in the newest log that has one."""
    logs = sorted(run_dir.glob("log.*liggghts"), key=lambda f: f.stat().st_mtime, reverse=True)
    for log in logs:
        found = pattern.findall(log.read_text(errors="replace"))
        if found:
            return found[-1]
    return None


def settled_column(run_dir: Path) -> Optional[dict]:
    """The settled column that the lift deck printed (the newest log that has it), with its
    packing fraction; None if no log has it (the pour, or a run that never finished a settle)."""
    found = _last_line(run_dir, SETTLED_LINE)
    if found is None:
        return None
    height, aspect_ratio = map(float, found)
    return {"settled_height_m": height, "settled_aspect_ratio": aspect_ratio}


def funnel_end(run_dir: Path) -> Optional[dict]:
    """The funnel at the end of the funnel deck's run, as it printed it (the newest log that has
    it): empty, jammed (beads at rest above its tip: an arch stopped the flow) or not empty
    (beads still moving at the time limit); None if no log has it. A fed funnel also gives
    the beads of the portions it never poured (n_beads_not_poured; 0 for one not fed), which
    n_beads_in_funnel counts among the beads above its tip."""
    found = _last_line(run_dir, FUNNEL_LINE)
    if found is None:
        return None
    state, step, time_s, left, tip, risen = found
    fed = _last_line(run_dir, FED_LINE)
    return {"funnel_state": state, "funnel_end_step": int(step),
            "funnel_end_time_s": float(time_s), "n_beads_in_funnel": int(left),
            "funnel_tip_m": float(tip), "funnel_risen_m": float(risen),
            "n_beads_not_poured": int(fed[2]) if fed else 0}


def _exists(out_dir) -> UserError:
    return UserError(f"{out_dir} exists: choose another --out, --force to replace it, "
                     "or --resume to continue it")


def create_run_folder(case: HeapCase, out_dir: Path, force=False) -> dict:
    """Make `out_dir` with the built chains, the meshes, case.json and deck.vars (the deck's
    -var options, for running the deck by hand or from a batch script). With force, whatever
    `out_dir` held goes, but for the lock of the run that replaces it (run_lock.py). Returns
    the preparation, with the code version of the run it prepares under "code"."""
    case.validate()
    held = [p for p in out_dir.iterdir() if p.name != LOCK_NAME] if out_dir.exists() else []
    if held:
        if not force:
            raise _exists(out_dir)
        for path in held:
            if path.is_dir() and not path.is_symlink():
                shutil.rmtree(path)
            else:
                path.unlink()
    out_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    prepared = prepare(case, out_dir)
    prepared["build_chains_s"] = round(time.monotonic() - t0, 2)
    code = code_version(out_dir, deck_of(case), prepared["variables"])
    write_text_atomic(out_dir / "case.json",
                      json.dumps({"case": case_record(case), "prepared": prepared,
                                  "code": code}, indent=2))
    options = " ".join(f"-var {name} {value}" for name, value in prepared["variables"].items())
    write_text_atomic(out_dir / "deck.vars", options + "\n")
    return {**prepared, "code": code}


@functools.lru_cache(maxsize=None)
def expected_version(case: HeapCase) -> dict:
    """The code version of the run that this code would prepare for `case` (prepared in a
    temporary folder): what a study compares its replicas' recorded versions with."""
    with tempfile.TemporaryDirectory(prefix="flexchain-identity-") as folder:
        return create_run_folder(case, Path(folder) / "run")["code"]


def _check_same_case(stored: dict, case: HeapCase, out_dir: Path):
    if {k: stored.get(k) for k in case_record(case)} != case_record(case):
        raise UserError(f"{out_dir} holds another case ({stored}): resume it with the same "
                        "options, or choose another --out")



def recorded_version(run_dir: Path):
    """The code version a run folder records: summary.json's if it is complete, else
    case.json's; None if it records none (made before versions were recorded)."""
    for name in ("summary.json", "case.json"):
        if (Path(run_dir) / name).is_file():
            return json.loads((Path(run_dir) / name).read_text()).get("code")
    return None


def _check_same_code(recorded, code: dict, out_dir: Path, what: str, allow_mixed: bool):
    """Refuse to continue a folder that another code version `what` (made, prepared), unless
    allow_mixed: its heap would be of neither version."""
    if allow_mixed or same_version(recorded, code):
        return
    raise UserError(f"{out_dir} was {what} by another code version ({describe(recorded)}) than "
                    f"this one ({describe(code)}): run the case again in another --out (or "
                    "--force), or give --allow-mixed to continue it anyway")


def _resume_point(case: HeapCase, out_dir: Path, allow_mixed: bool):
    """The stored preparation, the deck variables that continue `out_dir` from its best
    readable restart (none: from the start) and the code version of the continued run: the
    folder's, if this code (its decks and binary, on the folder's prepared files) makes the
    same run, else MIXED (with allow_mixed; refused without)."""
    stored = json.loads((out_dir / "case.json").read_text())
    _check_same_case(stored["case"], case, out_dir)
    prepared = stored["prepared"]
    now = code_version(out_dir, deck_of(case), prepared["variables"])
    _check_same_code(stored.get("code"), now, out_dir, "prepared", allow_mixed)
    start = {}
    for phase, restart in resume_points(out_dir, case.protocol):
        step = restart_step(out_dir, restart)
        if step is None:
            print(f"flexchain heap: skipped {restart}: LIGGGHTS cannot read it", file=sys.stderr)
            continue
        state = loop_state(restart, step)
        if state is None:
            print(f"flexchain heap: skipped {restart}: no loop state of its step {step} beside "
                  "it", file=sys.stderr)
            continue
        start = {"from_restart": 1, "start_phase": phase,
                 "restart_in": restart.relative_to(out_dir), **state}
        break
    return prepared, start, now if same_version(stored.get("code"), now) else dict(MIXED)


def run_heap(case: HeapCase, out_dir, nprocs=2, force=False, resume=False,
             allow_mixed=False, processors=None) -> dict:
    """Build, run and measure one case in `out_dir`; returns the summary (also summary.json).
    `processors`: the processor grids by phase (processors.parse_processors), None: LIGGGHTS's.
    With resume, a complete case returns its summary and a started one continues from its
    last restart; a folder whose run this code would not make the same way (its run or
    measure identity differs, provenance.py) is refused unless allow_mixed (its summary's code
    is then provenance.MIXED). The run holds the folder's run.lock: a folder that another run
    holds is refused."""
    out_dir = Path(out_dir)
    if force and resume:
        raise UserError("--force and --resume exclude each other")
    if resume and (out_dir / "summary.json").is_file():
        summary = json.loads((out_dir / "summary.json").read_text())
        _check_same_case(summary["inputs"], case, out_dir)
        # a summary without the deck's variables (one written by a stand-in, or by a code that
        # did not record them) is compared with what this code would prepare for the case
        variables = summary["inputs"].get("variables")
        now = (code_version(out_dir, deck_of(case), variables) if variables
               else expected_version(case))
        _check_same_code(summary.get("code"), now, out_dir, "made", allow_mixed)
        return summary
    if out_dir.exists() and not (force or resume):
        raise _exists(out_dir)
    resume = resume and out_dir.exists()
    with RunLock(out_dir):
        return _run_heap(case, out_dir, nprocs, force, resume, allow_mixed, processors or {})


def _run_heap(case: HeapCase, out_dir: Path, nprocs, force, resume, allow_mixed,
              processors) -> dict:
    started = time.monotonic()
    if resume and (out_dir / "case.json").is_file():
        prepared, start, code = _resume_point(case, out_dir, allow_mixed)
        log_name = next_log_name(out_dir)
    elif resume and out_dir.exists():
        raise UserError(f"{out_dir} has no case.json: it is not a heap run folder")
    else:
        prepared = create_run_folder(case, out_dir, force)
        start, log_name, code = {}, "log.liggghts", prepared["code"]

    timings = {"build_chains_s": prepared["build_chains_s"]}
    t0 = time.monotonic()
    grids = deck_variables(processors, case.protocol)
    ok, result = run_deck(case, out_dir, {**prepared["variables"], **grids, **start},
                          nprocs, log_name, prepared["max_steps"], prepared.get("geometry"))
    timings["liggghts_s"] = round(time.monotonic() - t0, 2)
    if not ok:
        raise UserError(f"LIGGGHTS stopped: {result} (see {out_dir / log_name})")
    loops = run_loops(result)
    timings["steps"] = sum(steps for _, _, steps, _ in loops)
    # bead-steps of the beads that move: a rough base's fixed beads are not integrated
    fixed = prepared.get("n_base_beads", 0)
    timings["bead_steps_per_s"] = round(
        sum(steps * (atoms - fixed) for _, _, steps, atoms in loops) / timings["liggghts_s"])

    t0 = time.monotonic()
    settled = settled_column(out_dir)
    if case.protocol == "lift" and settled is None:
        raise UserError(f"no log in {out_dir} reports the settled column: the deck is not "
                        f"{INPUTS / 'in.heap_lift'} of this version")
    funnel = funnel_end(out_dir) if case.protocol == "funnel" else None
    if case.protocol == "funnel" and funnel is None:
        raise UserError(f"no log in {out_dir} reports the funnel at the end: the deck is not "
                        f"{INPUTS / 'in.heap_funnel'} of this version")
    # Heights count from the base's top: the plate, or the rough base's layer of beads on it.
    base_z = bead_diameter() if case.base == "rough" else 0.0
    # The pour's base is a disk at z = 0: beads below it fell over its edge onto the catch plane.
    # The lift's and the funnel's plate has no edge.
    disk_radius, lost_below_z = ((PourGeometry.of(case).base_radius, 0.0)
                                 if case.protocol == "pour" else (None, None))
    # Beads above the funnel's tip at the end are held in it (a jam), no part of the heap.
    measurement = analyse_dump(out_dir / "final.dump", out_dir, base_z=base_z,
                               settled_height=settled["settled_height_m"] if settled else None,
                               disk_radius=disk_radius, lost_below_z=lost_below_z,
                               held_above_z=funnel["funnel_tip_m"] if funnel else None)
    if funnel:
        measurement.update(funnel)
    # how far the heap's axis (its upper half's mean x, y) lies from the base's and tube's
    measurement["centre_offset_m"] = math.hypot(*measurement["centre_m"])
    measurement.update(overlap_outputs(
        out_dir, plate_radius_of(case.protocol, case.base, disk_radius)))
    measurement["mass_g"] = 1e3 * case.bead_mass
    if settled:
        # the volume fraction of the settled column: N V_bead / (pi R^2 H)
        radius = float(prepared["variables"]["cylinder_radius"])
        measurement["tube_diameter_m"] = 2 * radius
        measurement["settled_aspect_ratio"] = settled["settled_aspect_ratio"]
        measurement["settled_packing"] = (case.n_beads * bead_volume(bead_diameter())
                                          / (math.pi * radius**2 * settled["settled_height_m"]))
    from flexchain_tools.measure.paraview import write_run_paraview   # vtk only when it is needed
    write_run_paraview(out_dir)   # chains.pvd and vtp/: the chains for ParaView
    timings["analysis_s"] = round(time.monotonic() - t0, 2)
    timings["total_s"] = round(time.monotonic() - started, 2)
    summary = {
        "status": "complete",
        "inputs": {**case_record(case), "nprocs": nprocs, "variables": prepared["variables"],
                   **({"processors": processors_options(processors)[1:]} if processors else {})},
        "outputs": measurement,
        "timings": timings,
        "liggghts_version": liggghts_version(result),
        "code": code,
    }
    write_text_atomic(out_dir / "summary.json", json.dumps(summary, indent=2))
    return summary
