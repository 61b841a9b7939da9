"""dump.read_local: the rows of a `dump local` file (compute bond/local and property/local)."""
import pytest

from flexchain_tools.measure.dump import DumpError, dump_steps, read_local, read_snapshot

LOCAL = """\
ITEM: TIMESTEP
0
ITEM: NUMBER OF ENTRIES
2
ITEM: BOX BOUNDS ff ff ff
-0.01 0.01
-0.01 0.01
0 0.02
ITEM: ENTRIES c_bp[1] c_bp[2] c_bl[1] c_bl[2]
1 2 0 0
2 3 5e-09 -0.0001
ITEM: TIMESTEP
100
ITEM: NUMBER OF ENTRIES
3
ITEM: BOX BOUNDS ff ff ff
-0.01 0.01
-0.01 0.01
0 0.02
ITEM: ENTRIES c_bp[1] c_bp[2] c_bl[1] c_bl[2]
2 1 1.25e-08 0.25
3 2 0 0
4 3 2.5e-09 -0.5
ITEM: TIMESTEP
200
ITEM: NUMBER OF ENTRIES
0
ITEM: BOX BOUNDS ff ff ff
-0.01 0.01
-0.01 0.01
0 0.02
ITEM: ENTRIES c_bp[1] c_bp[2] c_bl[1] c_bl[2]
"""


def test_local_rows_in_file_order(tmp_path):
    path = tmp_path / "links.dump"
    path.write_text(LOCAL)
    assert dump_steps(path) == [0, 100, 200]
    rows = read_local(path, step=100)
    assert list(rows.columns) == ["c_bp[1]", "c_bp[2]", "c_bl[1]", "c_bl[2]"]
    assert rows.values.tolist() == [[2, 1, 1.25e-08, 0.25], [3, 2, 0, 0], [4, 3, 2.5e-09, -0.5]]
    assert read_local(path, step=0)["c_bl[2]"].tolist() == [0.0, -0.0001]
    last = read_local(path)                       # step 200: no link left
    assert last.empty and list(last.columns) == list(rows.columns)
    with pytest.raises(DumpError, match="has no snapshot at step 50"):
        read_local(path, step=50)
    with pytest.raises(DumpError, match=r"lacks the column\(s\) id"):
        read_snapshot(path, step=100)


def test_a_truncated_local_dump_is_refused(tmp_path):
    path = tmp_path / "links.dump"
    path.write_text(LOCAL[:LOCAL.index("4 3 2.5e-09")])
    with pytest.raises(DumpError, match="announces 3 entries but holds only 2"):
        read_local(path)
