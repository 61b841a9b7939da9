"""A heap run survives being killed: --resume continues it from its restarts.

A resumed run continues the run that was never stopped exactly: from every restart that the
pour and the lift write (each phase's periodic ones, the lift's among them, and those of the
phase boundaries) it ends in the same final.dump, byte for byte.
"""
import json
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import flexchain
from flexchain_tools.core.checkout import INPUTS
from flexchain_tools.running.deck_runner import loop_state, resume_points
from flexchain_tools.running.liggghts import REPO_ROOT, run_liggghts

CASE = ["--protocol", "lift", "--preset", "quick", "--chain-length", 12, "--mu", 0.3, "--np", 2]
CASES = {"lift": CASE, "pour": ["--protocol", "pour", "--preset", "quick", "--np", 2]}
# What a prepared run folder holds (heap --prepare-only) besides its run.lock.
PREPARED = ("case.json", "deck.vars", "chains.data", "*.stl")
# The snapshot folders that a run fills as it goes.
SNAPSHOTS = ("dump", "vtk", "links")
RESUME_TIMEOUT = 1800   # s: the quick pour takes about 4 minutes on 2 ranks


def heap_command(out, *extra):
    return [sys.executable, "-m", "flexchain_tools", "heap", *map(str, CASE), "--out", str(out),
            *extra]


def run_heap(out, *extra):
    """Run the quick CASE in `out`; return (its summary, what it printed on stderr)."""
    result = subprocess.run(heap_command(out, *extra), cwd=REPO_ROOT, capture_output=True,
                            text=True, timeout=900,
                            env={**os.environ, "PYTHONPATH": str(REPO_ROOT / "scripts")})
    assert result.returncode == 0, result.stderr[-3000:]
    return json.loads((out / "summary.json").read_text()), result.stderr


def the_heap(summary):
    """A summary's measurement of the heap, without the path of the dump it was measured on."""
    return {key: value for key, value in summary["outputs"].items() if key != "dump"}


def descendants(pid) -> dict:
    """{pid: parent pid} of every live process below `pid` (from /proc)."""
    children = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue
        children.setdefault(int(fields[1]), []).append(int(stat.parent.name))
    found, todo = {}, [pid]
    while todo:
        parent = todo.pop()
        for child in children.get(parent, []):
            found[child] = parent
            todo.append(child)
    return found


def wait_gone(pids, what, timeout=5.0):
    deadline = time.monotonic() + timeout
    while any(alive(pid) for pid in pids):
        assert time.monotonic() < deadline, f"{what} of the killed heap live on: " + str(
            [pid for pid in pids if alive(pid)])
        time.sleep(0.01)


def alive(pid) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state != "Z"


def folder_state(folder) -> dict:
    return {path: (path.stat().st_size, path.stat().st_mtime_ns)
            for path in folder.rglob("*") if path.is_file()}


def kill_during(out, phase_line, delay_s):
    """Start the heap in `out`, SIGKILL its process group (Python and mpirun; Open MPI gives
    each rank a group of its own) `delay_s` s after the log shows `phase_line`; check that the
    ranks die with it and that nothing writes into `out` afterwards; return the log."""
    process = subprocess.Popen(heap_command(out), cwd=REPO_ROOT, stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL, start_new_session=True,
                               env={**os.environ, "PYTHONPATH": str(REPO_ROOT / "scripts")})
    log = out / "log.liggghts"
    deadline = time.monotonic() + 600
    try:
        while phase_line not in (log.read_text() if log.is_file() else ""):
            assert process.poll() is None, "the run ended before the phase to interrupt"
            assert time.monotonic() < deadline, f"no '{phase_line}' within 600 s"
            time.sleep(0.1)
        time.sleep(delay_s)
        assert process.poll() is None, "the run ended before it could be killed"
        below = descendants(process.pid)
    finally:
        os.killpg(process.pid, signal.SIGKILL)
        process.wait()
    launcher = [pid for pid, parent in below.items() if parent == process.pid]
    ranks = [pid for pid in below if pid not in launcher]
    assert len(launcher) == 1 and len(ranks) >= 2, f"not mpirun and 2 ranks: {below}"
    wait_gone(launcher, "mpirun")
    before = folder_state(out)    # the ranks got SIGKILL as mpirun died: they write no more
    wait_gone(ranks, "ranks")
    time.sleep(3.0)               # without their pdeathsig the ranks wrote for up to 3 s
    assert folder_state(out) == before, "files of the killed run changed after mpirun died"
    return log.read_text()


@pytest.fixture(scope="module")
def uninterrupted(quick_run):
    """The quick case run without a stop (conftest's quick_run, the same CASE): (its folder,
    its summary). The tests copy it before they change anything."""
    return quick_run, json.loads((quick_run / "summary.json").read_text())


def run_keeping_restarts(protocol, out) -> str:
    """Prepare the quick case of `protocol` in `out` and run its deck there as `heap` does,
    uninterrupted, with keep_restarts 1: a copy of every periodic restart and its loop state in
    restart/kept/<phase>.<a|b>.<step>.restart and .state. Returns the log."""
    result = flexchain("heap", *CASES[protocol], "--out", out, "--prepare-only")
    assert result.returncode == 0, result.stderr[-3000:]
    variables = json.loads((out / "case.json").read_text())["prepared"]["variables"]
    run_liggghts(INPUTS / f"in.heap_{protocol}", out, nprocs=2,
                 variables={**variables, "keep_restarts": 1}, timeout=RESUME_TIMEOUT)
    return (out / "log.liggghts").read_text()


def restarts_to_resume_from(run, log) -> dict:
    """{label: (files, line)} of every restart that `run` wrote, in the order written: its files
    ({name in restart/: file}: a periodic one with its loop state, as its slot's files, or a
    phase boundary's) and a text of the log's line that ends its writing."""
    written = re.findall(r"^\s*write_restart\s+restart/(\w+)\.tmp\.restart\s*$", log,
                         re.MULTILINE)
    kept = sorted(run.glob("restart/kept/*.restart"), key=lambda f: int(f.name.split(".")[2]))
    points, phase_kept = {}, {}
    for phase in dict.fromkeys(written):
        boundary = run / "restart" / f"{phase}.restart"
        if boundary.is_file():
            points[boundary.name] = ({boundary.name: boundary},
                                     f"restart/{phase}.tmp.restart restart/{boundary.name}")
            continue
        phase_kept[phase] = [f for f in kept if f.name.startswith(f"{phase}.")]
        for restart in phase_kept[phase]:
            slot = restart.name.rsplit(".", 2)[0]      # <phase>.<a|b>
            state = restart.with_suffix(".state")
            points[restart.name] = ({f"{slot}.restart": restart, f"{slot}.state": state},
                                    f"restart/kept/{state.name}")
    for phase, files in phase_kept.items():
        assert len(files) == written.count(phase), f"{phase}: not every restart was kept"
    return points


def log_until(log, text) -> str:
    """`log` up to the end of the line that holds `text`."""
    return log[:log.index("\n", log.index(text)) + 1]


@pytest.mark.parametrize("protocol", ["pour", "lift"])
def test_a_run_resumed_from_any_of_its_restarts_ends_in_the_same_final_dump(protocol, quick_run,
                                                                             tmp_path):
    run = tmp_path / "uninterrupted"
    log = run_keeping_restarts(protocol, run)
    final = (run / "final.dump").read_bytes()
    if protocol == "lift":   # keeping copies changes nothing: the heap of `heap`, quick_run's
        assert final == (quick_run / "final.dump").read_bytes()
    points = restarts_to_resume_from(run, log)
    assert len(points) >= {"pour": 2, "lift": 4}[protocol], f"too few restarts: {list(points)}"
    differ = []
    for label, (files, written) in points.items():
        # the folder of a run killed right after it wrote this restart, with no other restart:
        # its prepared files and the snapshots it had written by then
        out = tmp_path / label
        out.mkdir()
        for pattern in PREPARED:
            for path in run.glob(pattern):
                shutil.copy2(path, out)
        written_at = max(source.stat().st_mtime_ns for source in files.values())
        for folder in SNAPSHOTS:
            (out / folder).mkdir()
            for path in (run / folder).iterdir():
                if path.stat().st_mtime_ns <= written_at:
                    shutil.copy2(path, out / folder)
        (out / "log.liggghts").write_text(log_until(log, written))
        (out / "restart").mkdir()
        for name, source in files.items():
            shutil.copy2(source, out / "restart" / name)
        result = flexchain("heap", *CASES[protocol], "--out", out, "--resume",
                           timeout=RESUME_TIMEOUT)
        assert result.returncode == 0, f"{label}: {result.stderr[-3000:]}"
        restart = next(name for name in files if name.endswith(".restart"))
        assert f"read_restart restart/{restart}\n" in (out / "log.resume1.liggghts").read_text()
        if (out / "final.dump").read_bytes() != final:
            differ.append(label)
    assert not differ, f"resumed from {differ} of {list(points)}: another final.dump"


def test_a_run_killed_during_the_lift_resumes_to_the_same_heap(uninterrupted, tmp_path):
    out = tmp_path / "killed"
    # at a random moment of the lift, which takes several seconds of wall time in this preset
    log = kill_during(out, "flexchain: lift by", random.uniform(0.5, 3.0))
    assert "flexchain: lift written" not in log, "the lift was over before the kill"
    assert not (out / "summary.json").exists()
    # from the lift's newest periodic restart, or from its start if it had written none yet
    lift_restarts = sorted(out.glob("restart/lift.[ab].restart"), key=lambda f: f.stat().st_mtime)
    start = lift_restarts[-1] if lift_restarts else out / "restart" / "settled.restart"
    assert resume_points(out, "lift")[0] == (2, start)
    log = (out / "log.liggghts").read_text()
    resumed, _ = run_heap(out, "--resume")
    resumed_log = (out / "log.resume1.liggghts").read_text()
    assert f"read_restart restart/{start.name}" in resumed_log
    begun = "flexchain: lift resumed after" if lift_restarts else "flexchain: lift by"
    assert begun in resumed_log
    assert (out / "log.liggghts").read_text() == log        # new output goes to new files
    _, summary = uninterrupted
    assert the_heap(resumed) == the_heap(summary)
    assert (out / "final.dump").read_bytes() == (uninterrupted[0] / "final.dump").read_bytes()
    assert resumed["timings"]["steps"] < summary["timings"]["steps"]   # no settle again


def rest_phase_only(uninterrupted, out):
    """A copy of the uninterrupted case in `out` without its end: the rest phase's two periodic
    restarts are all that is left. Returns them, the newest first."""
    shutil.copytree(uninterrupted[0], out)
    for name in ("summary.json", "final.dump", "final.restart", "restart/lifted.restart"):
        (out / name).unlink()
    periodic = [out / "restart" / f"rest.{k}.restart" for k in "ab"]
    if not all(path.is_file() for path in periodic):
        pytest.fail("the quick rest phase wrote fewer than two periodic restarts")
    return sorted(periodic, key=lambda p: p.stat().st_mtime, reverse=True)


def test_a_truncated_restart_falls_back_to_the_other_one(uninterrupted, tmp_path):
    out = tmp_path / "truncated"
    newest, other = rest_phase_only(uninterrupted, out)
    newest.write_bytes(newest.read_bytes()[: newest.stat().st_size // 2])
    assert resume_points(out, "lift")[:2] == [(3, newest), (3, other)]
    resumed, stderr = run_heap(out, "--resume")
    assert f"skipped {newest}: LIGGGHTS cannot read it" in stderr
    assert f"read_restart restart/{other.name}" in (out / "log.resume1.liggghts").read_text()
    assert resumed["status"] == "complete"
    assert (out / "final.dump").read_bytes() == (uninterrupted[0] / "final.dump").read_bytes()


def test_a_restart_whose_loop_state_is_of_another_step_falls_back_to_the_other_one(
        uninterrupted, tmp_path):
    out = tmp_path / "interrupted"
    newest, other = rest_phase_only(uninterrupted, out)
    # A write interrupted between the two renames leaves the slot with a restart and a state of
    # different steps (here the other slot's state), or without its state.
    shutil.copy2(other.with_suffix(".state"), newest.with_suffix(".state"))
    resumed, stderr = run_heap(out, "--resume")
    assert f"skipped {newest}: no loop state of its step" in stderr
    assert f"read_restart restart/{other.name}" in (out / "log.resume1.liggghts").read_text()
    assert (out / "final.dump").read_bytes() == (uninterrupted[0] / "final.dump").read_bytes()


def test_a_periodic_restart_goes_with_the_loop_state_of_its_step(tmp_path):
    restart = tmp_path / "rest.a.restart"
    restart.write_bytes(b"")
    assert loop_state(restart, 1200) is None                          # no state beside it
    restart.with_suffix(".state").write_text("step 1200\nchecks_done 5\nrest_prev 7.5e-11\n")
    assert loop_state(restart, 1200) == {"rest_checks_done": "5", "rest_rest_prev": "7.5e-11"}
    assert loop_state(restart, 2400) is None                          # of another step
    assert loop_state(tmp_path / "settled.restart", 0) == {}          # a phase boundary's
    # the lift's chunks: the steps done and the steps of the whole lift
    lift = tmp_path / "lift.b.restart"
    lift.with_suffix(".state").write_text("step 4938\nsteps_done 4938\nsteps_total 119718\n")
    assert loop_state(lift, 4938) == {"lift_steps_done": "4938", "lift_steps_total": "119718"}
    lift.with_suffix(".state").write_text("step 4938\nchecks_done 2\nrest_prev 1e-9\n")
    assert loop_state(lift, 4938) is None                             # not the lift's state

