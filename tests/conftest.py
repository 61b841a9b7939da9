"""Shared fixtures: the LIGGGHTS binary and a runner that executes decks in a temporary folder."""
import os
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))

from flexchain_tools.liggghts import LIGGGHTS_BINARY, run_liggghts, thermo_tables  # noqa: E402

DECKS = Path(__file__).resolve().parent / "decks"


@pytest.fixture(scope="session")
def liggghts_binary():
    if not (LIGGGHTS_BINARY.is_file() and os.access(LIGGGHTS_BINARY, os.X_OK)):
        pytest.fail(f"{LIGGGHTS_BINARY} is missing: scripts/flexchain test builds it")
    return LIGGGHTS_BINARY


class DeckRun:
    """The result of one LIGGGHTS run: its folder, its screen output and its thermo tables."""

    def __init__(self, workdir, output):
        self.workdir = Path(workdir)
        self.output = output
        self.thermo = thermo_tables(output)


@pytest.fixture
def run_deck(liggghts_binary, tmp_path):
    """run_deck(deck_text_or_path, nprocs=1, subdir="run", **variables) -> DeckRun"""

    def run(deck, nprocs=1, subdir="run", **variables):
        workdir = tmp_path / subdir
        workdir.mkdir(parents=True, exist_ok=True)
        if isinstance(deck, Path):
            input_file = deck
        else:
            input_file = workdir / "in.deck"
            input_file.write_text(deck)
        output = run_liggghts(input_file, workdir, nprocs=nprocs, variables=variables,
                              binary=liggghts_binary, timeout=600)
        return DeckRun(workdir, output)

    return run
