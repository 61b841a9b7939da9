"""Shared fixtures: the LIGGGHTS binary, a runner that executes decks in a temporary folder, and
one quick heap run folder for the tests that read a real run."""
import os
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))

from flexchain_tools.running.liggghts import (LIGGGHTS_BINARY, REPO_ROOT,  # noqa: E402
                                              run_liggghts, thermo_tables)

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


def flexchain(*args, timeout=600):
    """Run the Python command line behind scripts/flexchain (the bootstrap is tested elsewhere)
    with the checkout's package; returns the CompletedProcess (text output)."""
    return subprocess.run([sys.executable, "-m", "flexchain_tools", *map(str, args)],
                          cwd=REPO_ROOT, capture_output=True, text=True, timeout=timeout,
                          env={**os.environ, "PYTHONPATH": str(REPO_ROOT / "scripts")})


@pytest.fixture(scope="session")
def quick_run(liggghts_binary, tmp_path_factory):
    """A complete run folder of `heap --protocol lift --preset quick --chain-length 12 --mu 0.3
    --np 2`, run once per session (about a minute). Tests read it; one that changes files works
    on a copy."""
    out = tmp_path_factory.mktemp("quick_run") / "heap-lift-M12-mu0.3-quick"
    result = flexchain("heap", "--protocol", "lift", "--preset", "quick", "--chain-length", 12,
                       "--mu", 0.3, "--np", 2, "--out", out, timeout=900)
    if result.returncode != 0:
        pytest.fail(f"the quick heap run failed (exit {result.returncode}):\n"
                    f"{result.stderr[-3000:]}")
    return out


@pytest.fixture(autouse=True)
def no_measured_layout(tmp_path_factory, monkeypatch):
    """The studies' default --jobs and --np do not come from this machine's layout.json
    (layout.py) unless a test stores one: each test gets an empty place for it."""
    from flexchain_tools.running import layout
    place = tmp_path_factory.mktemp("layout") / "layout.json"
    monkeypatch.setattr(layout, "layout_path", lambda: place)
