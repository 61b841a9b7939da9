"""How beads fall onto a processors grid: each rank's own beads and ghosts, counted against a
direct count on hand-made positions, and the grid that keeps the busiest rank smallest."""
import re

import numpy as np
import pytest

from flexchain_tools.cli import main
from flexchain_tools.measure.data_file import read_data_snapshot
from flexchain_tools.measure.decomposition import (Grid, best_grid, grid_summary, grids_of,
                                                   rank_loads)

BOX = np.array([[-0.1, 0.1], [-0.1, 0.1], [0.0, 2.0]])


def test_a_bead_belongs_to_the_brick_that_holds_it_and_is_a_ghost_of_its_neighbours():
    beads = np.array([[-0.05, -0.05, 0.5],     # brick (0, 0, 0), far from every face
                      [0.001, -0.05, 0.5],     # brick (1, 0, 0), 1 mm from the face x = 0
                      [0.0, 0.05, 1.0]])       # on the faces x = 0 and z = 1: the upper bricks
    loads = rank_loads(beads, BOX, Grid(2, 2, 2), cutghost=0.0115).set_index(["i", "j", "k"])
    assert loads.loc[(0, 0, 0), "n_local"] == 1 and loads.loc[(1, 0, 0), "n_local"] == 1
    assert loads.loc[(1, 1, 1), "n_local"] == 1 and loads["n_local"].sum() == 3
    # the bead 1 mm from x = 0 is a ghost of brick (0, 0, 0); the one on two faces of the
    # three bricks that share them
    assert loads.loc[(0, 0, 0), "n_ghost"] == 1
    assert loads.loc[(0, 1, 1), "n_ghost"] == 1 and loads.loc[(1, 1, 0), "n_ghost"] == 1
    assert loads.loc[(0, 1, 0), "n_ghost"] == 1 and loads["n_ghost"].sum() == 4


def test_a_tall_column_is_even_split_along_z_and_uneven_across():
    rng = np.random.default_rng(1)
    n = 20000
    r, phi = 0.008 * np.sqrt(rng.random(n)), 2 * np.pi * rng.random(n)
    column = np.column_stack([r * np.cos(phi), r * np.sin(phi), 2.0 * rng.random(n)])
    along = grid_summary(column, BOX, Grid(1, 1, 16), 0.0115)
    across = grid_summary(column, BOX, Grid(4, 4, 1), 0.0115)
    assert along["largest_over_mean"] == pytest.approx(1.0, abs=0.05)
    assert across["idle_ranks"] == 12 and across["largest_over_mean"] == pytest.approx(4, rel=0.05)
    # a brick 0.125 m tall holds the beads within 11.5 mm of its two faces as ghosts
    assert along["ghosts_of_largest"] == pytest.approx(2 * 0.0115 / 2.0 * n, rel=0.15)
    assert best_grid(column, BOX, 16, 0.0115)["grid"] == "1x1x16"


def test_the_grids_of_a_rank_count_are_square_across():
    assert [str(g) for g in grids_of(16)] == ["4x4x1", "2x2x4", "1x1x16"]
    assert [str(g) for g in grids_of(2)] == ["1x1x2"]
    with pytest.raises(ValueError, match="PXxPYxPZ"):
        Grid.parse("4x4")


def test_decompose_reads_a_data_file_and_splits_the_beads_extent_with_shrink_z(tmp_path, capsys):
    """The loose fill of a data file: 4 beads at z = 1, 2, 3, 4 mm in a box 10 mm tall. On the
    box 1x1x2 puts them all in the lower brick; on their extent in z, 2 in each."""
    data = tmp_path / "chains.data"
    atoms = "\n".join(f"{k} 1 0.0 0.0 {k * 1e-3} 0.002 7850 {k}" for k in range(1, 5))
    data.write_text("title line\n\n4 atoms\n0 bonds\n\n1 atom types\n\n"
                    "-0.005 0.005 xlo xhi\n-0.005 0.005 ylo yhi\n0.0 0.01 zlo zhi\n\n"
                    f"Atoms\n\n{atoms}\n")
    snapshot = read_data_snapshot(data)
    assert snapshot.step == 0 and list(snapshot.atoms.index) == [1, 2, 3, 4]
    assert snapshot.atoms["radius"].tolist() == [1e-3] * 4
    assert snapshot.box.tolist() == [[-0.005, 0.005], [-0.005, 0.005], [0.0, 0.01]]
    assert main(["decompose", str(data), "--grid", "1x1x2", "--ranks", "2",
                 "--ghost-cutoff", "0"]) == 0
    assert re.search(r"^1x1x2\s+2\s+4\s+2\.00\s", capsys.readouterr().out, re.MULTILINE)
    assert main(["decompose", str(data), "--grid", "1x1x2", "--ranks", "2",
                 "--ghost-cutoff", "0", "--shrink-z"]) == 0
    assert re.search(r"^1x1x2\s+2\s+2\s+1\.00\s", capsys.readouterr().out, re.MULTILINE)
    assert main(["decompose", str(data), "--step", "5"]) == 2
    assert "is a data file" in capsys.readouterr().err


def test_a_file_that_is_neither_dump_nor_data_file_is_refused(tmp_path, capsys):
    path = tmp_path / "notes.txt"
    path.write_text("some notes\n\nno box here\n")
    assert main(["decompose", str(path)]) == 2
    assert "neither a LIGGGHTS text dump nor a data file" in capsys.readouterr().err
