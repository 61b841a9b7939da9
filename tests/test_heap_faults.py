"""A heap run survives being killed: --resume continues it from its restarts.

The lift restarts from its start (restart/settled.restart), so a run killed during the lift and
resumed repeats it exactly: the same heap, bit for bit, as the run that was never stopped.
"""
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from flexchain_tools.running.deck_runner import resume_points
from flexchain_tools.running.liggghts import REPO_ROOT

CASE = ["--protocol", "lift", "--preset", "quick", "--chain-length", 12, "--mu", 0.3, "--np", 2]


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


def test_a_run_killed_during_the_lift_resumes_to_the_same_heap(uninterrupted, tmp_path):
    out = tmp_path / "killed"
    # at a random moment of the lift, which takes several seconds of wall time in this preset
    log = kill_during(out, "flexchain: lift by", random.uniform(0.5, 3.0))
    assert "flexchain: lift written" not in log, "the lift was over before the kill"
    assert not (out / "summary.json").exists()
    assert resume_points(out, "lift")[0] == (2, out / "restart" / "settled.restart")
    log = (out / "log.liggghts").read_text()
    resumed, _ = run_heap(out, "--resume")
    assert "flexchain: lift by" in (out / "log.resume1.liggghts").read_text()
    assert (out / "log.liggghts").read_text() == log        # new output goes to new files
    _, summary = uninterrupted
    assert the_heap(resumed) == the_heap(summary)
    assert resumed["timings"]["steps"] < summary["timings"]["steps"]   # no settle again


def test_a_truncated_restart_falls_back_to_the_other_one(uninterrupted, tmp_path):
    out = tmp_path / "truncated"
    shutil.copytree(uninterrupted[0], out)
    # Undo the end of the case: the rest phase's two periodic restarts are all that is left.
    for name in ("summary.json", "final.dump", "final.restart", "restart/lifted.restart"):
        (out / name).unlink()
    periodic = [out / "restart" / f"rest.{k}.restart" for k in "ab"]
    if not all(path.is_file() for path in periodic):
        pytest.fail("the quick rest phase wrote fewer than two periodic restarts")
    newest, other = sorted(periodic, key=lambda p: p.stat().st_mtime, reverse=True)
    newest.write_bytes(newest.read_bytes()[: newest.stat().st_size // 2])
    assert resume_points(out, "lift")[:2] == [(3, newest), (3, other)]
    resumed, stderr = run_heap(out, "--resume")
    assert f"skipped {newest}: LIGGGHTS cannot read it" in stderr
    assert f"read_restart restart/{other.name}" in (out / "log.resume1.liggghts").read_text()
    assert resumed["status"] == "complete"
