"""`heap --processors`: the processor grids of a run, for the whole run or per phase of the
lift, as the decks' variables; bad grids are refused before anything runs."""
import json
import re

import pytest

from conftest import flexchain
from flexchain_tools.cli import main
from flexchain_tools.core.errors import UserError
from flexchain_tools.measure.decomposition import Grid, grid_summary
from flexchain_tools.measure.dump import read_snapshot
from flexchain_tools.running.processors import (deck_variables, parse_processors,
                                                processors_options)


def test_grids_per_phase_become_the_lift_decks_variables_and_options_give_them_back():
    grids = parse_processors(["settle=1x1x64", "lift=2x2x16", "rest=8x8x1"], "lift", 64)
    assert grids == {"": (1, 1, 64), "lift": (2, 2, 16), "rest": (8, 8, 1)}
    # split in z, the lift's box follows the beads in z
    assert deck_variables(grids, "lift") == {"px": 1, "py": 1, "pz": 64,
                                             "lift_px": 2, "lift_py": 2, "lift_pz": 16,
                                             "rest_px": 8, "rest_py": 8, "rest_pz": 1,
                                             "zboundary": "s"}
    assert "zboundary" not in deck_variables(parse_processors(["4x4x1"], "lift", 16), "lift")
    assert processors_options(grids) == ["--processors", "1x1x64", "lift=2x2x16", "rest=8x8x1"]
    assert parse_processors(processors_options(grids)[1:], "lift", 64) == grids
    # one grid for the whole run, of any protocol
    assert deck_variables(parse_processors(["2x1x1"], "pour", 2), "pour") == {"px": 2, "py": 1,
                                                                            "pz": 1}
    assert "zboundary" not in deck_variables(parse_processors(["1x1x2"], "pour", 2), "pour")
    assert parse_processors(None, "pour", 2) == {} and processors_options({}) == []


@pytest.mark.parametrize("texts, protocol, message", [
    (["2x2"], "lift", "--processors takes grids PXxPYxPZ of whole numbers >= 1, optionally "
                      "after PHASE=, got '2x2'"),
    (["0x2x2"], "lift", "got '0x2x2'"),
    (["2x2x1"], "lift", "--processors 2x2x1: 2x2x1 is 4 bricks, but the run has --np 2 rank(s)"),
    (["lift=2x1x1"], "pour", "only the lift has phases of their own (settle, lift, rest); give "
                             "the pour one grid PXxPYxPZ"),
    (["fall=2x1x1"], "lift", "the lift's phases are settle, lift, rest, not 'fall'"),
    (["1x1x2", "settle=2x1x1"], "lift", "--processors gives the start two grids"),
])
def test_bad_grids_are_refused_with_what_is_valid(texts, protocol, message):
    with pytest.raises(UserError) as error:
        parse_processors(texts, protocol, 2)
    assert message in str(error.value)


def test_the_heap_command_refuses_a_bad_grid_before_it_prepares_anything(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["heap", "--protocol", "lift", "--preset", "quick", "--np", "2",
                 "--processors", "lift=4x1x1", "--prepare-only", "--out", str(out)]) == 2
    assert "4x1x1 is 4 bricks, but the run has --np 2" in capsys.readouterr().err
    assert not out.exists()


def test_prepare_only_prints_the_mpirun_line_with_the_grids(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["heap", "--protocol", "lift", "--preset", "quick", "--beads", "240", "--np",
                 "2", "--processors", "1x1x2", "rest=2x1x1", "--prepare-only",
                 "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "$(cat deck.vars) -var px 1 -var py 1 -var pz 2 -var rest_px 2 -var rest_py 1 " \
           "-var rest_pz 1 -var zboundary s" in printed


SKIN = 0.5e-3         # m, the neighbour skin of inputs/model.settings
GRID_LINE = re.compile(r"^\s+(\d+) by (\d+) by (\d+) MPI processor grid", re.MULTILINE)


def test_a_lift_phase_on_a_grid_of_its_own_starts_again_from_the_restart_before_it(
        quick_run, tmp_path):
    """inputs/in.heap_lift clears everything after the settle and after the lift and reads the
    restart of the phase before on the phase's grid. On the grid that the run had anyway, that
    is a resume in the same process: the same final.dump byte for byte as the run without.
    On other grids each phase runs on its own."""
    log = (quick_run / "log.liggghts").read_text()
    grid = "x".join(GRID_LINE.findall(log)[0])
    case = ["heap", "--protocol", "lift", "--preset", "quick", "--chain-length", 12, "--mu", 0.3,
            "--np", 2]
    same = tmp_path / "same"
    result = flexchain(*case, "--processors", grid, f"lift={grid}", f"rest={grid}", "--out",
                       same, timeout=900)
    assert result.returncode == 0, result.stderr[-3000:]
    output = (same / "log.liggghts").read_text()
    assert len(re.findall(r"^flexchain: regrid: phase", output, re.MULTILINE)) == 2
    assert (same / "final.dump").read_bytes() == (quick_run / "final.dump").read_bytes()

    own = tmp_path / "own"
    result = flexchain(*case, "--processors", "settle=1x1x2", "lift=2x1x1", "rest=1x2x1",
                       "--out", own, timeout=900)
    assert result.returncode == 0, result.stderr[-3000:]
    output = (own / "log.liggghts").read_text()
    assert GRID_LINE.findall(output) == [("1", "1", "2"), ("2", "1", "1"), ("1", "2", "1")]
    summary = json.loads((own / "summary.json").read_text())
    assert summary["inputs"]["processors"] == ["1x1x2", "lift=2x1x1", "rest=1x2x1"]
    assert summary["outputs"]["n_beads"] == 720
    # Split in z, the box followed the beads down as they settled: its top is the column's (a
    # bead moves by at most half the skin between rebuilds), and its two slices share the
    # column; the data file's box of the run without the split is taller than the column.
    settled = read_snapshot(own / "dump/heap.0.dump")
    top = settled.atoms["z"].max()
    assert abs(settled.box[2][1] - top) < SKIN
    halves = grid_summary(settled.atoms[["x", "y", "z"]].to_numpy(), settled.box,
                          Grid(1, 1, 2), 0.0)
    assert halves["largest_over_mean"] < 1.2
    unsplit = read_snapshot(quick_run / "dump/heap.0.dump")
    assert unsplit.box[2][1] > 1.5 * unsplit.atoms["z"].max()
