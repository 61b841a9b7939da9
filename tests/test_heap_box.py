"""The heap decks' box (inputs/heap_start.in): the data file sets it, fixed in x and y, and in z
its top follows a bead that rises above it. A lift's tube at high friction carries beads up
with it, by up to its lift, above the loose fill that set the box (at mu = 1 a bead riding the
16 mm tube's wall left a box of 1.1 times the fill, and the run stopped with lost atoms)."""
import numpy as np

from flexchain_tools.core.checkout import INPUTS
from flexchain_tools.model.chain_builder import ChainSet, Cylinder, write_data_file

D0 = 0.002
BOX_TOP = 0.01       # m
SPEED = 1.0          # m/s, upward
STEPS = 20000        # of the settings' 8e-7 s: 16 mm at 1 m/s, less 1.3 mm of fall


def test_a_bead_that_rises_above_the_box_stays_and_the_box_follows_it(run_deck, tmp_path):
    chains = ChainSet(np.array([[[0.0, 0.0, 0.005]]]), D0, 7850.0, 0.0005, 0.001, 140.0,
                      Cylinder(0.01, BOX_TOP), BOX_TOP, 0.1, 1)
    (tmp_path / "run").mkdir()
    write_data_file(chains, tmp_path / "run" / "chains.data",
                    domain=[[-0.01, 0.01], [-0.01, 0.01], [-0.005, BOX_TOP]])
    run = run_deck(f"""
variable       from_restart index 0
variable       data_file index chains.data
include        {INPUTS}/heap_start.in
include        {INPUTS}/model.settings
velocity       all set 0.0 0.0 {SPEED}
variable       z equal z[1]
thermo_style   custom step atoms zhi v_z
thermo_modify  lost error
thermo         1000
run            {STEPS}
""", inputs=INPUTS)
    table = run.thermo[-1]
    last = table.iloc[-1]
    time = STEPS * 8.0e-7
    expected = 0.005 + SPEED * time - 9.81 * time**2 / 2
    # the bead flew freely, nearly twice the box's first height up, and is still in the run;
    # the box's top follows it at each neighbour list rebuild
    assert last["Atoms"] == 1
    assert abs(last["z"] - expected) < 1e-9 and last["z"] > 1.9 * BOX_TOP
    assert last["Zhi"] > last["z"] - 0.001
