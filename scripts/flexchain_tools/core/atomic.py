"""Atomic file output: write to a temporary file in the same folder, then rename it into place.

A reader therefore sees the old file, no file or the complete new one, never a partial one.
Two writers that each read a file, add to it and write it back hold the folder's lock
(locked_folder) around that, so that neither loses what the other added.
"""
import contextlib
import fcntl
import os
import tempfile
from pathlib import Path


@contextlib.contextmanager
def atomic_path(path):
    """Yield a temporary path next to `path`; on success rename it to `path`, else delete it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(handle)
    os.chmod(temporary, 0o666 & ~_umask())  # mkstemp makes it private; give it the usual mode
    try:
        yield Path(temporary)
        os.replace(temporary, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(temporary)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_text_atomic(path, text: str):
    with atomic_path(path) as temporary:
        temporary.write_text(text)


@contextlib.contextmanager
def locked_folder(folder):
    """Hold an exclusive flock(2) on `folder` itself, waiting for another holder to let go. The
    lock is on the folder, not on a file in it, because atomic_path replaces the files."""
    fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)                     # closing the descriptor drops the flock
