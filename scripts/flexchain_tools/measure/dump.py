"""Reading LIGGGHTS text dumps into pandas: the beads (`dump custom`) and the links (`dump local`).

A snapshot is the block
    ITEM: TIMESTEP / step / ITEM: NUMBER OF ATOMS / n / ITEM: BOX BOUNDS ... / 3 lines /
    ITEM: ATOMS col1 col2 ... / n rows
and becomes a DataFrame indexed by the atom id, with the header's column names. A `dump local`
(e.g. of compute bond/local) writes ENTRIES instead of ATOMS, or the word that `dump_modify label`
sets, and its rows have no id: read_local gives them in file order. The decks' links dump is one
(`dump_modify links label LINKS`, one row per link); read_links names its columns
(LINK_COLUMNS).
"""
import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from flexchain_tools.core.errors import UserError


class DumpError(UserError):
    """The file is not a complete LIGGGHTS text dump with the columns needed."""


@dataclass
class Snapshot:
    step: int
    box: np.ndarray          # ((xlo, xhi), (ylo, yhi), (zlo, zhi))
    atoms: pd.DataFrame      # one row per atom, indexed by id, sorted


@dataclass
class LinkSnapshot:
    step: int
    box: np.ndarray
    links: pd.DataFrame      # one row per link, in the dump's order (LINK_COLUMNS)
    path: Path

    @property
    def has_ids(self) -> bool:
        """Whether the rows name their beads (dumps written before the decks dumped the ids
        hold only dist, eng and force)."""
        return "batom1" in self.links.columns

    def require_ids(self, purpose="attributing links to beads"):
        if not self.has_ids:
            raise DumpError(f"{self.path} has no bead ids (columns {' '.join(self.links.columns)})"
                            f": {purpose} needs them; dumps of the current decks have batom1 "
                            "batom2 btype (inputs/heap_output.in, heap_dumps.in): run the case again")


@dataclass
class _Entry:
    step: int
    n_atoms: int
    box: np.ndarray
    columns: list
    label: str               # the word of the ITEM lines: ATOMS, ENTRIES, LINKS, ...
    offset: int              # byte offset of the first atom row
    line: int                # its line number (from 1), for messages


def _expect(handle, path, line_no, prefix):
    line = handle.readline()
    if not line:
        raise DumpError(f"{path} is truncated: it ends at line {line_no} where '{prefix}' "
                        "was expected")
    text = line.decode(errors="replace").strip()
    if not text.startswith(prefix):
        raise DumpError(f"{path} is not a LIGGGHTS text dump: line {line_no} is '{text[:60]}', "
                        f"expected '{prefix}'")
    return text


def _number(handle, path, line_no, kind):
    line = handle.readline()
    try:
        return kind(line.split()[0]) if kind is int else [float(x) for x in line.split()[:2]]
    except (ValueError, IndexError):
        if not line:
            raise DumpError(f"{path} is truncated at line {line_no}") from None
        raise DumpError(f"{path}: line {line_no} should hold a number, got "
                        f"'{line.decode(errors='replace').strip()[:60]}'") from None


def index_dump(path) -> list:
    """The snapshots in a dump: step, row count, box, columns, label and where their rows
    begin."""
    path = Path(path)
    if not path.is_file():
        raise DumpError(f"{path} does not exist or is not a file")
    if path.stat().st_size == 0:
        raise DumpError(f"{path} is empty")
    entries = []
    line_no = 0
    with open(path, "rb") as handle:
        while True:
            line = handle.readline()
            line_no += 1
            if not line:
                break
            if not line.strip():
                continue
            if not line.startswith(b"ITEM: TIMESTEP"):
                raise DumpError(f"{path} is not a LIGGGHTS text dump: line {line_no} is "
                                f"'{line.decode(errors='replace').strip()[:60]}', expected "
                                "'ITEM: TIMESTEP'")
            step = _number(handle, path, line_no + 1, int)
            label = _expect(handle, path, line_no + 2, "ITEM: NUMBER OF ").split()[-1]
            n_atoms = _number(handle, path, line_no + 3, int)
            _expect(handle, path, line_no + 4, "ITEM: BOX BOUNDS")
            box = np.array([_number(handle, path, line_no + 5 + k, float) for k in range(3)])
            if box.shape != (3, 2):
                raise DumpError(f"{path}: the box bounds of step {step} are incomplete")
            header = _expect(handle, path, line_no + 8, f"ITEM: {label}")
            columns = header.split()[2:]
            if not columns:
                raise DumpError(f"{path}: the ITEM: {label} line of step {step} names no "
                                "columns")
            offset = handle.tell()
            last = b"\n"
            for k in range(n_atoms):
                row = handle.readline()
                if not row:
                    raise DumpError(f"{path} is truncated: step {step} announces {n_atoms} "
                                    f"{label.lower()} but holds only {k}")
                last = row
            if not last.endswith(b"\n"):
                raise DumpError(f"{path} is truncated: the last row of step {step} is incomplete")
            entries.append(_Entry(step, n_atoms, box, columns, label, offset, line_no + 9))
            line_no += 8 + n_atoms
    if not entries:
        raise DumpError(f"{path} holds no snapshot")
    return entries


def dump_steps(path) -> list:
    """The time steps of the snapshots in a dump, in file order."""
    return [entry.step for entry in index_dump(path)]


def read_snapshot(path, step=None, require=("id", "x", "y", "z")) -> Snapshot:
    """The snapshot at `step` (default: the last one) of a text dump, as a Snapshot.

    `require` names the columns that must be present; `id` becomes the index.
    """
    path = Path(path)
    entry = _pick(path, index_dump(path), step)
    return Snapshot(entry.step, entry.box, _read_atoms(path, entry, require))


def read_snapshots(path, require=("id",)) -> dict:
    """Every snapshot of a text dump: {step: DataFrame indexed by atom id}, in file order."""
    path = Path(path)
    return {entry.step: _read_atoms(path, entry, require) for entry in index_dump(path)}


# The columns of the decks' links dump (inputs/heap_output.in): `compute property/local batom1
# batom2 btype` and `compute bond/local dist eng force` list the same links in the same order.
# `force` is the link force along the line of centres, positive when it pushes the beads apart.
LINK_COLUMNS = {"c_link_atoms[1]": "batom1", "c_link_atoms[2]": "batom2",
                "c_link_atoms[3]": "btype", "c_links[1]": "dist", "c_links[2]": "eng",
                "c_links[3]": "force"}
# Links dumps written before the decks dumped the bead ids.
OLD_LINK_COLUMNS = {"index": "index", "c_links[1]": "dist", "c_links[2]": "eng",
                    "c_links[3]": "force"}


def read_links(path, step=None) -> LinkSnapshot:
    """The links at `step` (default: the last snapshot) of a links dump (links/links.<step>.dump).

    Columns: batom1 batom2 (the beads' atom ids) btype dist (centre distance, m) eng (J) force
    (N, positive = pushing apart); older dumps have index dist eng force (has_ids is False)."""
    path = Path(path)
    entry = _pick(path, index_dump(path), step)
    if entry.label != "LINKS":
        raise DumpError(f"{path} is not a links dump: its rows are {entry.label}, not LINKS")
    for names in (LINK_COLUMNS, OLD_LINK_COLUMNS):
        if entry.columns == list(names):
            break
    else:
        raise DumpError(f"{path}: step {entry.step} has the columns {' '.join(entry.columns)}; "
                        f"a links dump has {' '.join(LINK_COLUMNS)} (or, before the bead ids, "
                        f"{' '.join(OLD_LINK_COLUMNS)})")
    links = _read_rows(path, entry).rename(columns=names)
    for name in ("batom1", "batom2", "btype", "index"):
        if name in links.columns:
            links[name] = links[name].astype(np.int64)
    return LinkSnapshot(entry.step, entry.box, links, path)


def read_local(path, step=None) -> pd.DataFrame:
    """The rows of the snapshot at `step` (default: the last one) of a `dump local` file, in
    file order, with the columns of its ITEM line."""
    path = Path(path)
    return _read_rows(path, _pick(path, index_dump(path), step))


def _pick(path, entries, step):
    if step is None:
        return entries[-1]
    matches = [entry for entry in entries if entry.step == step]
    if not matches:
        steps = [entry.step for entry in entries]
        shown = ", ".join(map(str, steps[:5] + (["..."] if len(steps) > 10 else [])
                              + steps[max(5, len(steps) - 5):]))
        raise DumpError(f"{path} has no snapshot at step {step}; its steps are {shown}")
    return matches[-1]


def _read_atoms(path, entry, require) -> pd.DataFrame:
    required = ["id", *[name for name in require if name != "id"]]
    missing = [name for name in required if name not in entry.columns]
    if missing:
        raise DumpError(f"{path}: step {entry.step} lacks the column(s) {', '.join(missing)}; "
                        f"it has {' '.join(entry.columns)} (dump custom with "
                        f"{' '.join(required)} is needed)")
    atoms = _read_rows(path, entry)
    if atoms["id"].duplicated().any():
        raise DumpError(f"{path}: step {entry.step} lists an atom id twice")
    return atoms.set_index("id").sort_index()


def _read_rows(path, entry) -> pd.DataFrame:
    if entry.n_atoms == 0:   # e.g. the links of free beads (M = 1)
        return pd.DataFrame({name: pd.Series(dtype=float) for name in entry.columns})
    with open(path, "rb") as handle:
        handle.seek(entry.offset)
        rows = b"".join(handle.readline() for _ in range(entry.n_atoms))
    try:
        atoms = pd.read_csv(io.BytesIO(rows), sep=r"\s+", header=None, names=entry.columns,
                            engine="c")
    except (pd.errors.ParserError, ValueError) as error:
        raise DumpError(f"{path}: the rows of step {entry.step} do not match its "
                        f"{len(entry.columns)} columns ({error})") from None
    not_numeric = [name for name in atoms.columns if not pd.api.types.is_numeric_dtype(atoms[name])]
    if not_numeric:
        raise DumpError(f"{path}: step {entry.step} has non-numeric values in column(s) "
                        f"{', '.join(not_numeric)}")
    if len(atoms) != entry.n_atoms or atoms.isna().any().any():
        bad = int(atoms.isna().any(axis=1).to_numpy().argmax()) if len(atoms) else 0
        raise DumpError(f"{path}: step {entry.step} has a row with too few or bad values "
                        f"(line {entry.line + bad}); the file may be truncated or corrupt")
    return atoms

