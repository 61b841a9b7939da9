"""`heap --protocol funnel --feed-beads N`, the fed funnel: the case and its options, the fill
built in portions that wait clear of the rising funnel, and a small real run in which each
portion waits, held still, until fewer than half a portion of the poured beads are left above
the tip, is poured without overlap, and the run ends at rest only once every portion is poured;
stopped and resumed, it pours on from the portion it had reached."""
import json
import re

import numpy as np
import pytest

from conftest import flexchain
from flexchain_tools.core.checkout import INPUTS
from flexchain_tools.core.errors import UserError
from flexchain_tools.measure.data_file import read_data_snapshot
from flexchain_tools.measure.dump import read_snapshot
from flexchain_tools.model.chain_builder import ChainSet, Cylinder, write_data_file
from flexchain_tools.model.heap_case import FunnelGeometry, case_name, make_case
from flexchain_tools.running.liggghts import run_liggghts

M, BEADS, FEED = 12, 720, 240           # three portions of 20 chains
# mu is given, not the chains' calibrated default: the steps at which the portions pour (the
# stopped run below) are those of this trajectory
CASE = ["--protocol", "funnel", "--preset", "quick", "--chain-length", M, "--beads", BEADS,
        "--kn", 1e4, "--feed-beads", FEED, "--mu", 0.105, "--np", 2]
D0 = 0.002
FED = re.compile(r"^flexchain: funnel fed chains (\d+) to (\d+) at step (\d+), moved by (\S+) m: "
                 r"(\d+) poured beads were above the tip", re.MULTILINE)


def fed_lines(log: str):
    return [(int(a), int(b), int(step), float(moved), int(above))
            for a, b, step, moved, above in FED.findall(log)]


@pytest.fixture(scope="module")
def fed_heap(liggghts_binary, tmp_path_factory):
    out = tmp_path_factory.mktemp("fed") / "heap"
    result = flexchain("heap", *CASE, "--out", out)
    assert result.returncode == 0, result.stderr[-3000:]
    return out, json.loads((out / "summary.json").read_text()), result


# --- the case --------------------------------------------------------------------------------

def test_the_feed_is_whole_chains_of_the_funnel_only():
    case = make_case("funnel", M, 0.3, "quick", beads=BEADS, feed_beads=FEED)
    assert case.feed_chains == 20 and case_name(case) == "funnel-M12-mu0.3-quick-fed240"
    assert make_case("funnel", M, 0.3, "quick", beads=BEADS).feed_chains is None
    for protocol in ("lift", "pour"):
        with pytest.raises(UserError, match=f"--feed-beads .* the {protocol} has no such funnel"):
            make_case(protocol, M, 0.3, "quick", beads=BEADS, feed_beads=FEED)
    with pytest.raises(UserError, match="not a whole number of chains of M = 12: use 240 or 252"):
        make_case("funnel", M, 0.3, "quick", beads=BEADS, feed_beads=250)
    for bad in (6, 732, 0):
        with pytest.raises(UserError, match=r"from one chain \(12 beads\) to the case's 720"):
            make_case("funnel", M, 0.3, "quick", beads=BEADS, feed_beads=bad)


def test_the_command_line_refuses_a_feed_for_the_lift(tmp_path):
    result = flexchain("heap", "--protocol", "lift", "--preset", "quick", "--feed-beads", 240,
                       "--prepare-only", "--out", tmp_path / "x")
    assert result.returncode != 0 and "the lift has no such funnel" in result.stderr
    assert not (tmp_path / "x").exists()


def test_the_portions_not_poured_wait_clear_of_the_rising_funnel(tmp_path):
    out = tmp_path / "prepared"
    result = flexchain("heap", *CASE, "--prepare-only", "--out", out)
    assert result.returncode == 0, result.stderr
    prepared = json.loads((out / "case.json").read_text())["prepared"]
    variables = prepared["variables"]
    geometry = FunnelGeometry.of(make_case("funnel", M, 0.3, "quick", beads=BEADS))
    assert int(variables["feed_chains"]) == 20 and float(variables["feed_threshold"]) == 120
    assert int(variables["chain_length"]) == M
    assert float(variables["funnel_top"]) == pytest.approx(geometry.funnel_top, abs=1e-15)
    # the data file's beads by molecule: the first portion in the hopper, the others lifted
    # above the highest the funnel can rise to, each portion above the one before
    atoms = read_data_snapshot(out / "chains.data").atoms
    portion = ((atoms["mol"] - 1) // 20).to_numpy()
    z = atoms["z"].to_numpy()
    assert z[portion == 0].min() > geometry.funnel_top
    assert z[portion == 1].min() > geometry.funnel_top + geometry.max_rise + D0 / 2
    for k in (0, 1):
        assert z[portion == k].max() + D0 <= z[portion == k + 1].min() + 1e-12


# --- the next portion, on a state made by hand (inputs/funnel_feed.in) ---------------------------

# Chains of two beads 2.5 mm apart; the tip at 2 cm, the hopper's bottom (the funnel's top) at
# 4 cm, the funnel risen by 3 mm. Chains 1 and 2 are poured: 1 on the plate, 2 above the tip at
# z2; chains 3 and 4 wait, one portion each, at 8 and 10 cm.
FEED_DECK = """
variable       from_restart index 0
variable       data_file index chains.data
include        {inputs}/heap_start.in
group          poured molecule <> 1 2
variable       moving index poured
include        {inputs}/model.settings
variable       tip equal 0.02
variable       tip_gap index 0.02
variable       top_speed index 0.1
include        {inputs}/funnel_heap.in
fix            funnel_risen all property/atom funnel_risen scalar yes no no 0.0
compute        risen all reduce max f_funnel_risen
variable       feed_chains index 1
variable       chain_length index 2
variable       funnel_top index 0.04
variable       step_now equal step
variable       rest_prev equal 5.0
group          third molecule 3
group          fourth molecule 4
thermo_style   custom step c_in_funnel c_risen
run            0
set            group all property/atom funnel_risen 0.003
run            0
include        {inputs}/funnel_feed.in
print          "fed: $(count(poured)) $(bound(third,zmin)) $(bound(fourth,zmin)) ${{rest_prev}}"
run            0
include        {inputs}/funnel_feed.in
print          "fed: $(count(poured)) $(bound(third,zmin)) $(bound(fourth,zmin)) ${{rest_prev}}"
"""


def feed_state(run_deck, tmp_path, z2, threshold):
    positions = np.array([[(0.0, 0.0, 0.001), (0.0025, 0.0, 0.001)],
                          [(0.0, 0.0, z2), (0.0025, 0.0, z2)],
                          [(0.0, 0.0, 0.08), (0.0025, 0.0, 0.08)],
                          [(0.0, 0.0, 0.1), (0.0025, 0.0, 0.1)]])
    chains = ChainSet(positions, D0, 7850.0, 0.0005, 0.001, 140.0, Cylinder(0.02, 0.12),
                      0.12, 0.1, 1)
    (tmp_path / "run").mkdir(exist_ok=True)
    write_data_file(chains, tmp_path / "run" / "chains.data",
                    domain=[[-0.03, 0.03], [-0.03, 0.03], [-0.005, 0.12]])
    run = run_deck(FEED_DECK.format(inputs=INPUTS), inputs=INPUTS, kn=1e4, kt=1e4, dt=8.1e-6,
                   feed_threshold=threshold)
    return [tuple(map(float, line.split()[1:]))
            for line in run.output.splitlines() if line.startswith("fed: ")]


@pytest.mark.parametrize("z2, floor", [(0.025, 0.043), (0.05, 0.05)])
def test_the_next_portion_goes_one_diameter_above_the_hopper_and_the_poured_beads(
        run_deck, tmp_path, z2, floor):
    # 2 poured beads above the tip, fewer than 3: chain 3 is poured, its lowest bead moved to a
    # diameter above the higher of the hopper's bottom (4 cm + 3 mm risen) and the highest
    # poured bead; the check does not count as at rest. Then 4 are above the tip (chain 3 among
    # them, not yet fallen): chain 4 waits.
    first, second = feed_state(run_deck, tmp_path, z2, threshold=3)
    assert first[0] == 6 and first[1] == pytest.approx(floor + D0, abs=1e-12)
    assert first[2] == 0.1 and first[3] == 1e30
    assert second == (6, first[1], 0.1, 1e30)


def test_no_portion_while_as_many_poured_beads_as_the_threshold_are_above_the_tip(run_deck,
                                                                                 tmp_path):
    first, second = feed_state(run_deck, tmp_path, 0.025, threshold=2)
    assert first == (4, 0.08, 0.1, 5.0) and second == first


# --- a small real run -----------------------------------------------------------------------------

def test_every_portion_is_poured_once_the_funnel_has_run_low(fed_heap):
    out, summary, result = fed_heap
    outputs = summary["outputs"]
    assert outputs["funnel_state"] == "empty" and outputs["n_beads_not_poured"] == 0
    assert outputs["regime"] == "pile", outputs["regime_reason"]
    log = (out / "log.liggghts").read_text()
    assert "flexchain: fed funnel: 60 of 60 chains poured, 0 beads not poured" in log
    fed = fed_lines(log)
    assert [(a, b) for a, b, *_ in fed] == [(21, 40), (41, 60)]
    # each when fewer than half a portion of the poured beads were above the tip, moved down
    assert all(above < FEED / 2 and moved < 0 for *_, moved, above in fed)
    assert "fed 240 beads at a time" in result.stdout
    # poured without overlap: a portion dropped into other beads would overlap them by a good
    # part of R; the unfed funnel's contacts overlap by about 1% of R here
    assert outputs["max_overlap_forming"] < 0.05


def test_a_portion_waits_held_still_until_it_is_poured(fed_heap):
    out, _, _ = fed_heap
    fed = fed_lines((out / "log.liggghts").read_text())
    start = read_snapshot(out / "dump" / "heap.0.dump", require=("id", "mol", "z")).atoms
    for first, last, step, _, _ in fed:
        waiting = start.index[(start["mol"] >= first) & (start["mol"] <= last)]
        for dump in (out / "dump").glob("heap.*.dump"):
            dump_step = int(dump.name.split(".")[1])
            atoms = read_snapshot(dump, require=("id", "x", "y", "z")).atoms.loc[waiting]
            if dump_step <= step:
                np.testing.assert_array_equal(atoms[["x", "y", "z"]].to_numpy(),
                                              start.loc[waiting, ["x", "y", "z"]].to_numpy())
            else:
                assert not np.array_equal(atoms["z"].to_numpy(), start.loc[waiting, "z"])




def test_a_stopped_fed_funnel_pours_on_from_the_portion_it_reached(fed_heap, tmp_path,
                                                                   liggghts_binary):
    _, whole, _ = fed_heap
    out = tmp_path / "stopped"
    assert flexchain("heap", *CASE, "--prepare-only", "--out", out).returncode == 0
    prepared = json.loads((out / "case.json").read_text())["prepared"]
    # Stopped after 9 checks of 0.01 s, with a restart after each: the whole run poured its
    # second portion by check 8 and its third after check 9.
    check = 1235
    fed = fed_lines((fed_heap[0] / "log.liggghts").read_text())
    assert fed[0][2] <= 8 * check and fed[1][2] > 9 * check
    run_liggghts(INPUTS / "in.heap_funnel", out, nprocs=2,
                 variables={**prepared["variables"], "max_funnel_time": 0.09,
                            "restart_time": 0.01},
                 binary=liggghts_binary, timeout=600)
    (out / "final.restart").unlink()
    assert [(a, b) for a, b, *_ in fed_lines((out / "log.liggghts").read_text())] == [(21, 40)]
    result = flexchain("heap", *CASE, "--out", out, "--resume")
    assert result.returncode == 0, result.stderr[-3000:]
    resumed = (out / "log.resume1.liggghts").read_text()
    assert "read_restart restart/funnel." in resumed
    assert [(a, b) for a, b, *_ in fed_lines(resumed)] == [(41, 60)]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["outputs"]["funnel_state"] == "empty"
    assert summary["outputs"]["n_beads_not_poured"] == 0
    assert summary["inputs"] == whole["inputs"]
