"""Files written whole (atomic_path) and the folder lock of writers that read, add and write
back (locked_folder), which keeps two studies in one folder from losing each other's rows."""
import fcntl
import os

import pandas as pd
import pytest

from flexchain_tools.core.atomic import atomic_path, locked_folder, write_text_atomic
from flexchain_tools.studies import sweep


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    path = tmp_path / "results.csv"
    write_text_atomic(path, "old\n")
    with pytest.raises(RuntimeError):
        with atomic_path(path) as temporary:
            temporary.write_text("half")
            raise RuntimeError("stopped while writing")
    assert path.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["results.csv"]


def is_locked(folder) -> bool:
    """Whether another holder has `folder`'s lock: a try that does not wait for it."""
    fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        return False
    except BlockingIOError:
        return True
    finally:
        os.close(fd)


def test_the_folder_is_locked_while_held_and_free_after(tmp_path):
    assert not is_locked(tmp_path)
    with locked_folder(tmp_path):
        assert is_locked(tmp_path)
    assert not is_locked(tmp_path)
    with pytest.raises(RuntimeError):
        with locked_folder(tmp_path):
            raise RuntimeError("a failed write")
    assert not is_locked(tmp_path)


def test_write_results_reads_and_writes_under_the_folders_lock(tmp_path, monkeypatch):
    merge = sweep._merge_and_write
    locked = []

    def merge_and_look(results, out_dir):
        locked.append(is_locked(out_dir))
        return merge(results, out_dir)

    monkeypatch.setattr(sweep, "_merge_and_write", merge_and_look)
    table = pd.DataFrame({"row": ["aggregate"], "regime": ["pile"], "chain_length": [1],
                          "angle_of_repose_deg": [30.0], "angle_sem_deg": [0.5]})
    sweep.write_results(table, tmp_path)
    assert locked == [True] and not is_locked(tmp_path)
    assert pd.read_csv(tmp_path / "results.csv")["angle_of_repose_deg"].tolist() == [30.0]
