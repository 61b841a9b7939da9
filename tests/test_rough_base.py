"""The pour's base: the random layer of fixed beads (rough_base.py) and the geometry that sizes
the base and the funnel for a case (heap_case.PourGeometry)."""
import math
import re

import numpy as np
import pytest
from scipy.spatial import cKDTree

from flexchain_tools.core.errors import UserError
from flexchain_tools.model.chain_builder import bead_volume
from flexchain_tools.model.heap_case import (BASE_MARGIN, BULK_PACKING, FLATTEST_CONE_DEG,
                                             PourGeometry, cone_radius, hopper_radius, make_case)
from flexchain_tools.model.rough_base import DEFAULT_COVERAGE, rough_base

D = 0.002


@pytest.mark.parametrize("radius, seed", [(0.02, 1), (0.05, 2)])
def test_the_base_is_a_monolayer_of_separate_beads_inside_the_disk(radius, seed):
    centres = rough_base(radius, D, seed=seed)
    assert (centres[:, 2] == D / 2).all()
    assert (np.hypot(centres[:, 0], centres[:, 1]) <= radius - D / 2).all()
    nearest = cKDTree(centres[:, :2]).query(centres[:, :2], k=2)[0][:, 1]
    assert nearest.min() >= D * (1 - 1e-12)
    coverage = len(centres) * (D / 2) ** 2 / radius**2
    assert 0.9 * DEFAULT_COVERAGE < coverage <= DEFAULT_COVERAGE


def test_the_base_is_random_but_repeatable():
    a, b = rough_base(0.03, D, seed=1), rough_base(0.03, D, seed=1)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a[:10], rough_base(0.03, D, seed=2)[:10])
    # no lattice (where every nearest neighbour lies at one distance): they spread over a range
    nearest = cKDTree(a[:, :2]).query(a[:, :2], k=2)[0][:, 1]
    assert np.percentile(nearest, 90) > 1.1 * np.percentile(nearest, 10)


@pytest.mark.parametrize("radius, coverage, message", [
    (0.02, 0.6, "coverage must lie in (0, 0.547)"),
    (0.02, 0.0, "coverage must lie in (0, 0.547)"),
    (0.001, 0.5, "holds no bead"),
])
def test_bad_bases_are_refused(radius, coverage, message):
    with pytest.raises(UserError, match=re.escape(message)):
        rough_base(radius, D, coverage)


@pytest.mark.parametrize("n_beads", [720, 4800, 38400])
def test_the_base_holds_the_flattest_cone_and_the_funnel_clears_the_steepest(n_beads):
    case = make_case("pour", 12, 0.3, beads=n_beads)
    pour = PourGeometry.of(case)
    bulk = case.n_beads * bead_volume(D) / BULK_PACKING
    flattest = cone_radius(bulk, FLATTEST_CONE_DEG)
    assert pour.base_radius >= BASE_MARGIN * flattest
    assert pour.hopper_radius == hopper_radius(case.n_beads)
    # a cone of the bulk volume at 60 degrees stays below the orifice, on the base's layer
    steep = cone_radius(bulk, 60.0) * math.tan(math.radians(60.0))
    assert pour.funnel_bottom >= steep + 2 * D
    assert pour.funnel_top - pour.funnel_bottom == pytest.approx(
        (pour.hopper_radius - pour.orifice_radius) * math.tan(math.radians(60.0)))


def test_a_cone_of_the_base_radius_has_the_volume_it_was_sized_for():
    volume = 1e-5
    r = cone_radius(volume, 30.0)
    assert math.pi * r**2 * r * math.tan(math.radians(30.0)) / 3 == pytest.approx(volume)


def test_the_base_is_a_pour_option():
    assert make_case("pour", 12, 0.3).base == "rough"
    assert make_case("pour", 12, 0.3, base="flat").base == "flat"
    assert make_case("lift", 12, 0.3).base is None
    with pytest.raises(UserError, match="--base must be one of rough, flat"):
        make_case("pour", 12, 0.3, base="bumpy")
    with pytest.raises(UserError, match="--base sets the pour's base"):
        make_case("lift", 12, 0.3, base="rough")
