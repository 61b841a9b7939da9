"""One run per run folder (run_lock.py): a folder that a live process holds is refused with
its pid, a lock whose holder is gone is taken over, and `heap` itself holds it."""
import os
import socket
import subprocess
import sys

import pytest

from flexchain_tools.cli import main
from flexchain_tools.core.errors import UserError
from flexchain_tools.running.run_lock import RunLock

HOLD = """
import sys, time
sys.path.insert(0, sys.argv[2])
from flexchain_tools.running.run_lock import RunLock
with RunLock(sys.argv[1]):
    print("held", flush=True)
    time.sleep(120)
"""


@pytest.fixture
def held(tmp_path):
    """A run folder whose lock another live process holds: (folder, that process)."""
    folder = tmp_path / "run"
    scripts = os.path.join(os.path.dirname(__file__), "..", "scripts")
    holder = subprocess.Popen([sys.executable, "-c", HOLD, str(folder), scripts],
                              stdout=subprocess.PIPE, text=True)
    assert holder.stdout.readline() == "held\n"
    yield folder, holder
    holder.kill()
    holder.wait()


def test_a_folder_held_by_a_live_run_is_refused_naming_its_pid(held, capsys):
    folder, holder = held
    with pytest.raises(UserError, match=f"is being run by pid {holder.pid} on "):
        with RunLock(folder):
            pass
    for mode in ("--resume", "--force"):
        assert main(["heap", "--preset", "quick", "--out", str(folder), mode]) == 2
        error = capsys.readouterr().err
        assert error.startswith(f"flexchain heap: error: {folder} is being run by pid "
                                f"{holder.pid} on ") and error.count("\n") == 1
    assert sorted(p.name for p in folder.iterdir()) == ["run.lock"]   # --force removed nothing


def test_the_lock_of_a_killed_run_is_taken_over_with_a_message(held, capsys):
    folder, holder = held
    holder.kill()
    holder.wait()
    with RunLock(folder):
        assert (folder / "run.lock").read_text() == f"pid {os.getpid()} on {socket.gethostname()}\n"
    assert f"took over the stale lock of pid {holder.pid} on " in capsys.readouterr().err
    assert (folder / "run.lock").read_text() == ""         # released: it names no one
    with RunLock(folder):
        pass
    assert capsys.readouterr().err == ""                   # not stale: no message
