"""How beads fall onto a processors grid: each rank's own beads and ghosts, counted against a
direct count on hand-made positions, and the grid that keeps the busiest rank smallest."""
import numpy as np
import pytest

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
