"""One and two MPI ranks compute the same forces and torques on a pour's state.

A pour on 1 rank and on 2 ranks is two trajectories of a chaotic system, so single heaps differ;
what must not differ is the force field. The state is a quick pour stopped mid-way (chains in
the funnel, on the rough base and crossing the boundary between the two subdomains, beads
touching the meshes), written as a restart. From it, 1 and 2 ranks must give the same per-bead
forces and torques up to round-off (the sums over contacts run in another order): after one
step, and after 1,000 steps, in which new contacts with the walls form. Round-off differences
grow by about a factor 10 per 250 steps here (the flow is chaotic), to 1e-16 m after 1,000
steps; a contact that depends on the order of the work (a bead touching two facets of the
funnel, of which the mesh kept only the first one it came to, with facets merged by a mesh
`curvature` above the 5 degrees between them) differed by 11% of its force after 397 steps.
"""
import json

import numpy as np
import pytest

from conftest import DECKS, flexchain
from flexchain_tools.core.checkout import INPUTS
from flexchain_tools.measure.dump import read_snapshot
from flexchain_tools.model.rough_base import BASE_MOLECULE
from flexchain_tools.running.liggghts import run_liggghts

MID_POUR_TIME = 0.12   # s: the first beads reach the base after about 0.1 s, the last by 0.25 s
# (steps, the largest difference of a position in m, of a force or torque relative to the largest)
CHECKS = [(1, 1e-15, 1e-10), (1000, 1e-12, 1e-8)]


@pytest.fixture(scope="module")
def mid_pour(tmp_path_factory, liggghts_binary):
    """A quick pour's run folder holding restart `mid.restart`, taken MID_POUR_TIME s in."""
    out = tmp_path_factory.mktemp("pour_ranks") / "pour"
    result = flexchain("heap", "--preset", "quick", "--prepare-only", "--out", out)
    assert result.returncode == 0, result.stderr
    prepared = json.loads((out / "case.json").read_text())["prepared"]
    variables = {**prepared["variables"], "max_pour_time": MID_POUR_TIME}
    run_liggghts(INPUTS / "in.heap_pour", out, nprocs=2, variables=variables,
                 binary=liggghts_binary, timeout=600)
    (out / "final.restart").rename(out / "mid.restart")
    return out, variables, prepared["geometry"]


def run_steps(folder, variables, steps, nprocs, binary):
    """The beads' positions, forces and torques `steps` steps after mid.restart."""
    name = f"forces.{steps}.np{nprocs}.dump"
    run_liggghts(DECKS / "in.pour_steps", folder, nprocs=nprocs, binary=binary,
                 variables={**variables, "restart_in": "mid.restart", "steps": steps,
                            "forces_dump": name},
                 log_file=f"log.{steps}.np{nprocs}", timeout=600)
    return read_snapshot(folder / name).atoms.sort_index()


def test_the_mid_pour_state_has_what_the_comparison_needs(mid_pour, liggghts_binary):
    folder, variables, geometry = mid_pour
    beads = run_steps(folder, variables, 1, 1, liggghts_binary)
    poured = beads[beads["mol"] != BASE_MOLECULE]
    funnel = (poured["z"] > geometry["funnel_bottom"]) & (poured["z"] < geometry["funnel_top"])
    on_base = poured["z"] < 3e-3
    crossing = poured.groupby("mol")["x"].agg(lambda x: (x.min() < 0) & (x.max() > 0))
    assert funnel.sum() > 50, "no beads left in the funnel"
    assert on_base.sum() > 50, "no heap on the base yet"
    assert crossing.sum() > 5, "no chain crosses the subdomain boundary x = 0"
    assert (beads["mol"] == BASE_MOLECULE).sum() > 100, "no rough base"


@pytest.mark.parametrize("steps, position_tolerance, force_tolerance", CHECKS)
def test_forces_and_torques_agree_on_one_and_two_ranks(mid_pour, liggghts_binary, steps,
                                                       position_tolerance, force_tolerance):
    folder, variables, _ = mid_pour
    one, two = (run_steps(folder, variables, steps, n, liggghts_binary) for n in (1, 2))
    assert list(one.index) == list(two.index)
    positions = np.abs(one[["x", "y", "z"]].to_numpy() - two[["x", "y", "z"]].to_numpy()).max()
    assert positions < position_tolerance, f"positions differ by up to {positions:.2e} m"
    for columns in (["fx", "fy", "fz"], ["tqx", "tqy", "tqz"]):
        a, b = one[columns].to_numpy(), two[columns].to_numpy()
        scale = np.abs(a).max()
        assert scale > 0
        worst = np.abs(a - b).max() / scale
        assert worst < force_tolerance, \
            f"{columns}: largest difference {worst:.2e} of the largest value"
