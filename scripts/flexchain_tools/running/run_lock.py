"""One run per run folder: `heap` holds run.lock in the folder while it runs.

The lock is an flock(2) on run.lock, which holds the pid and host of the holder. The kernel
drops it when the holder's process is gone, however it ended; a lock file that still names a
process is then stale and is taken over with a message. The LIGGGHTS ranks do not hold the
lock themselves: they die with their launcher (liggghts.DIE_WITH_PARENT), so that no rank of a
run whose lock is free writes into the folder.
"""
import fcntl
import os
import socket
import sys
from pathlib import Path

from flexchain_tools.core.errors import UserError

LOCK_NAME = "run.lock"


class RunLock:
    """`with RunLock(run_dir):` holds run_dir/run.lock (creating run_dir) or raises UserError
    naming the holder."""

    def __init__(self, run_dir, stream=None):
        self.path = Path(run_dir) / LOCK_NAME
        self.stream = stream or sys.stderr
        self.fd = None

    def __enter__(self):
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _read(fd)
            os.close(fd)
            raise UserError(f"{self.path.parent} is being run by {holder or 'another process'}: "
                            "wait for that run to end, or stop it, before running this folder "
                            "again") from None
        stale = _read(fd)
        if stale:
            print(f"flexchain heap: took over the stale lock of {stale} on "
                  f"{self.path.parent} (that run is gone)", file=self.stream)
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"pid {os.getpid()} on {socket.gethostname()}\n".encode(), 0)
        self.fd = fd
        return self

    def __exit__(self, *exc):
        os.ftruncate(self.fd, 0)         # a lock released in order names no holder
        os.close(self.fd)                # closing the descriptor drops the flock
        self.fd = None


def _read(fd) -> str:
    return os.pread(fd, 200, 0).decode(errors="replace").strip()
