"""The beads of a LIGGGHTS data file (chains.data, as the chain builder writes it): their
positions and the box, as a Snapshot of step 0, so that what reads a dump's snapshot (the
processor-grid shares of `decompose`) reads the loose fill before a run too."""
from pathlib import Path

import numpy as np
import pandas as pd

from flexchain_tools.measure.dump import DumpError, Snapshot

# The Atoms lines of the hybrid granular molecular style: id type x y z diameter density molecule
ATOM_COLUMNS = ["id", "type", "x", "y", "z", "diameter", "density", "mol"]


def is_data_file(path) -> bool:
    """Whether `path` is a data file rather than a text dump (which opens with ITEM:)."""
    with open(path, "rb") as handle:
        return not handle.readline().startswith(b"ITEM:")


def read_data_snapshot(path) -> Snapshot:
    """The Atoms section and the box of a data file, as a Snapshot at step 0 (radius column
    from the diameter)."""
    path = Path(path)
    box, rows, section = {}, [], None
    for number, line in enumerate(path.read_text().splitlines()[1:], start=2):
        words = line.split("#")[0].split()
        if len(words) == 4 and words[2][1:] == "lo" and words[3][1:] == "hi":
            box[words[2][0]] = (float(words[0]), float(words[1]))
        elif words and words[0].isalpha():
            section = words[0]
        elif words and section == "Atoms":
            if len(words) < len(ATOM_COLUMNS):
                raise DumpError(f"{path}:{number}: an Atoms line of the hybrid granular "
                                f"molecular style has {len(ATOM_COLUMNS)} columns "
                                f"({' '.join(ATOM_COLUMNS)}), this one {len(words)}")
            rows.append(words[:len(ATOM_COLUMNS)])
    if set(box) != {"x", "y", "z"} or not rows:
        raise DumpError(f"{path} is neither a LIGGGHTS text dump nor a data file with a box "
                        "(xlo xhi, ylo yhi, zlo zhi) and an Atoms section")
    atoms = pd.DataFrame(rows, columns=ATOM_COLUMNS).astype(float)
    atoms = atoms.astype({"id": int, "type": int, "mol": int}).set_index("id").sort_index()
    atoms["radius"] = atoms["diameter"] / 2
    return Snapshot(0, np.array([box["x"], box["y"], box["z"]]), atoms)
