"""The decks' links dump (inputs/heap_output.in, heap_dumps.in, heap_final.in): the rows of `compute
property/local batom1 batom2 btype` and `compute bond/local dist eng force` are the same links in
the same order, on 1 and 2 ranks with newton_bond off as in the decks; and the reader."""
import numpy as np
import pytest

from flexchain_tools.measure.dump import DumpError, read_links, read_snapshot
from flexchain_tools.model.chain_builder import Cylinder, build_chains, write_data_file
from flexchain_tools.running.liggghts import REPO_ROOT

RADIUS = 0.008        # the tube (m)
DT = 2.5e-6
DUMP_STEPS = 1000

DECK = f"""\
atom_style     hybrid granular molecular
atom_modify    map array
boundary       f f f
newton         off
communicate    single vel yes
units          si
read_data      chains.data
variable       inputs index {REPO_ROOT / 'inputs'}
include        {REPO_ROOT / 'inputs' / 'model.settings'}
include        {REPO_ROOT / 'inputs' / 'heap_output.in'}
include        {REPO_ROOT / 'inputs' / 'heap_dumps.in'}
fix  floor all wall/gran ${{contact_model}} primitive type 1 zplane 0.0
fix  tube all wall/gran ${{contact_model}} primitive type 1 zcylinder {RADIUS} 0.0 0.0
variable       step_now equal step
run            3000
include        {REPO_ROOT / 'inputs' / 'heap_final.in'}
"""


@pytest.fixture(scope="module")
def chains():
    return build_chains(20, 12, Cylinder(RADIUS, 0.05), packing=0.12, seed=3)


@pytest.fixture(scope="module", params=[1, 2], ids=["1rank", "2ranks"])
def falling_chains(request, chains, liggghts_binary, tmp_path_factory):
    """Chains falling into a tube for 3000 steps, dumped every 1000 steps and at the end."""
    from flexchain_tools.running.liggghts import run_liggghts

    workdir = tmp_path_factory.mktemp(f"links_np{request.param}")
    top = chains.fill_height + 0.004
    write_data_file(chains, workdir / "chains.data",
                    domain=[[-RADIUS - 0.002, RADIUS + 0.002]] * 2 + [[-0.002, top]])
    (workdir / "in.links").write_text(DECK)
    output = run_liggghts(workdir / "in.links", workdir, nprocs=request.param,
                          binary=liggghts_binary, timeout=600,
                          variables={"kn": 1e5, "kt": 1e5, "dt": DT, "mu": 0.3,
                                     "dump_time": DUMP_STEPS * DT})
    assert f"on {request.param} procs" in output
    return workdir


def snapshots(workdir):
    pairs = [(workdir / f"dump/heap.{step}.dump", workdir / f"links/links.{step}.dump")
             for step in range(0, 3001, DUMP_STEPS)]
    return pairs + [(workdir / "final.dump", workdir / "final.links.dump")]


def test_each_row_names_the_beads_of_its_distance(falling_chains, chains):
    bonds = {tuple(pair) for pair in chains.bonds()}
    for bead_dump, links_dump in snapshots(falling_chains):
        beads = read_snapshot(bead_dump).atoms
        links = read_links(links_dump)
        assert links.step == read_snapshot(bead_dump).step
        table = links.links
        assert links.has_ids and list(table.columns) == ["batom1", "batom2", "btype", "dist",
                                                         "eng", "force"]
        # every link once (newton_bond off: the rank of the lower id lists it)
        assert len(table) == chains.n_bonds
        assert {tuple(sorted(p)) for p in table[["batom1", "batom2"]].to_numpy()} == bonds
        assert (table["btype"] == 1).all()
        # the distance that bond/local gives on a row is that of the beads property/local names
        first = beads.loc[table["batom1"], ["x", "y", "z"]].to_numpy()
        second = beads.loc[table["batom2"], ["x", "y", "z"]].to_numpy()
        np.testing.assert_allclose(table["dist"], np.linalg.norm(first - second, axis=1),
                                   rtol=0, atol=1e-11)


def test_the_chains_moved_and_some_links_pull(falling_chains):
    """Guards the test above against a trivial case: links at their built length only."""
    start = read_links(falling_chains / "links/links.0.dump").links
    end = read_links(falling_chains / "final.links.dump").links
    assert np.abs(end["dist"].to_numpy() - start["dist"].to_numpy()).max() > 1e-5
    assert (end["force"] < 0).any()     # attraction: a link in tension


def test_positions_are_dumped_with_ten_digits(falling_chains):
    row = (falling_chains / "dump/heap.3000.dump").read_text().splitlines()[9].split()
    assert max(len(value.lstrip("-").replace(".", "").lstrip("0")) for value in row[3:6]) >= 9


OLD_LINKS = """\
ITEM: TIMESTEP
100
ITEM: NUMBER OF LINKS
2
ITEM: BOX BOUNDS ff ff ff
-0.1 0.1
-0.1 0.1
0 0.2
ITEM: LINKS index c_links[1] c_links[2] c_links[3]
1 0.00204502 1.01332e-11 -4.50181e-07
2 0.00238487 7.40631e-10 -3.84872e-06
"""


def test_old_links_dumps_read_without_ids(tmp_path):
    path = tmp_path / "links.100.dump"
    path.write_text(OLD_LINKS)
    links = read_links(path)
    assert not links.has_ids
    assert links.links["dist"].tolist() == [0.00204502, 0.00238487]
    assert links.links["force"].tolist() == [-4.50181e-07, -3.84872e-06]
    with pytest.raises(DumpError, match="has no bead ids .*attributing links to beads needs "
                                        "them.*run the case again"):
        links.require_ids()


def test_a_links_dump_with_other_columns_is_refused(tmp_path):
    path = tmp_path / "links.100.dump"
    path.write_text(OLD_LINKS.replace("index c_links[1]", "index c_other[1]"))
    with pytest.raises(DumpError, match="a links dump has c_link_atoms"):
        read_links(path)


def test_free_beads_have_an_empty_links_dump(tmp_path):
    path = tmp_path / "links.0.dump"
    text = OLD_LINKS.replace("NUMBER OF LINKS\n2", "NUMBER OF LINKS\n0")
    path.write_text("\n".join(text.splitlines()[:9]).replace(
        "index c_links[1] c_links[2] c_links[3]",
        "c_link_atoms[1] c_link_atoms[2] c_link_atoms[3] c_links[1] c_links[2] c_links[3]") + "\n")
    links = read_links(path)
    assert links.has_ids and len(links.links) == 0
