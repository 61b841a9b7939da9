"""`scripts/flexchain bench`: the smoke run of the issue (every case ran and produced numbers; no
timing is asserted), the packing cache, the timing parser and bad input."""
import json
import math
import os
import subprocess

import pandas as pd
import pytest

from flexchain_tools.bench import (BREAKDOWN, CASES, mean_contacts, parse_liggghts_timing)
from flexchain_tools.errors import UserError
from flexchain_tools.liggghts import REPO_ROOT

BEADS = 2000          # 83 chains of 24: 1992 beads
STEPS = 200


def flexchain(*args, cache, cwd=REPO_ROOT, timeout=900):
    """scripts/flexchain itself, bootstrap included, with a private packing cache."""
    return subprocess.run([str(REPO_ROOT / "scripts" / "flexchain"), *map(str, args)],
                          cwd=cwd, capture_output=True, text=True, timeout=timeout,
                          env={**os.environ, "FLEXCHAIN_CACHE_DIR": str(cache)})


@pytest.fixture(scope="module")
def smoke(liggghts_binary, tmp_path_factory):
    top = tmp_path_factory.mktemp("bench")
    result = flexchain("bench", "--beads", BEADS, "--steps", STEPS, "--out", top / "out",
                       cache=top / "cache")
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-3000:]
    return top, result


def test_every_case_ran_on_one_and_two_ranks_and_gave_numbers(smoke):
    top, result = smoke
    report = json.loads((top / "out" / "bench.json").read_text())
    summary = pd.DataFrame(report["summary"])
    assert sorted(zip(summary["case"], summary["np"])) == sorted(
        (case, n) for case in CASES for n in (1, 2))
    assert (summary["repeats"] == 3).all()
    assert (summary["atoms"] == 1992).all() and (summary["steps"] == STEPS).all()
    for column in ("loop_time_s", "bead_steps_per_s", "peak_rss_mb", "pair_s",
                   "contact_pairs", "contact_steps_per_pair_s"):
        values = summary[column]
        assert values.map(math.isfinite).all() and (values > 0).all(), column
    # the chain cases spend time on links and angles, the unlinked ones do not
    bond = summary.set_index(["case", "np"])["bond_s"]
    assert bond["chains"].min() > 0 and bond["lammps"].min() > 0
    assert bond["unlinked"].max() < 0.1 * bond["chains"].min()
    # a rank of LIGGGHTS or LAMMPS holds more than the ~10 MB floor of the measuring process
    assert (summary["peak_rss_mb"] > 15).all()
    runs = pd.read_csv(top / "out" / "runs.csv")
    assert len(runs) == len(CASES) * 2 * 3
    assert set(f"{name}_s" for name in BREAKDOWN) <= set(runs.columns)
    assert len(pd.read_csv(top / "out" / "bench.csv")) == len(CASES) * 2
    assert report["versions"]["liggghts"].startswith("LIGGGHTS-PUBLIC 3.8.0")
    assert "22 Jul 2025" in report["versions"]["lammps"]
    names = {r["ratio"] for r in report["ratios"]}
    assert {"chains / unlinked throughput, np 1", "chains / lammps throughput, np 2",
            "chains: np 2 / np 1 throughput"} <= names
    assert all(math.isfinite(r["value"]) and r["value"] > 0 for r in report["ratios"])
    # the printed table has a row per case and rank count, and the ratios with their targets
    rows = [line.split()[:2] for line in result.stdout.splitlines()]
    for case in CASES:
        assert [case, "1"] in rows and [case, "2"] in rows, case
    assert "chains / lammps throughput, np 1:" in result.stdout and "target >= 1.5" in result.stdout


def test_the_packings_are_cached_and_a_used_folder_is_refused(smoke):
    top, first = smoke
    assert "packing: building" in first.stderr
    (chains,) = (top / "cache" / "bench-packings").glob("N2000-M24-*")
    meta = json.loads((chains / "packing.json").read_text())
    assert meta["packing"]["beads"] == 1992 and meta["packing"]["chains"] == 83
    # at rest: below 1e-10 J per bead (a bead moving at 2.5 mm/s)
    assert meta["packing"]["kinetic_energy"] < 1e-10 * 1992
    (beads,) = (top / "cache" / "bench-packings").glob("N1992-M1-*")
    assert json.loads((beads / "packing.json").read_text())["packing"]["beads"] == 1992

    # (a relative --out, from another folder)
    again = flexchain("bench", "--beads", BEADS, "--steps", 20, "--warmup", 0, "--repeats", 1,
                      "--np", 1, "--cases", "chains", "--out", "again", cache=top / "cache",
                      cwd=top)
    assert again.returncode == 0, again.stderr[-3000:]
    assert (top / "again" / "bench.json").is_file()
    assert "packing: reusing" in again.stderr and "packing: building" not in again.stderr

    before = (top / "out" / "bench.json").read_text()
    refused = flexchain("bench", "--beads", BEADS, "--out", top / "out", cache=top / "cache")
    assert refused.returncode == 2
    assert "already holds a benchmark; give a new --out" in refused.stderr
    assert (top / "out" / "bench.json").read_text() == before


@pytest.mark.parametrize("args, message", [
    (["--steps", 0], "--steps must be at least 1"),
    (["--warmup", -1], "--warmup must be at least 0"),
    (["--repeats", 0], "--repeats must be at least 1"),
    (["--np", 0], "--np takes rank counts of at least 1"),
    (["--beads", 10], "--beads must be at least one chain of 24 beads"),
    (["--chain-length", 0], "the chain length must be at least 1"),
])
def test_bad_options_are_refused_before_anything_runs(tmp_path, args, message):
    result = flexchain("bench", *args, "--out", tmp_path / "out", cache=tmp_path / "cache")
    assert result.returncode == 2
    assert f"flexchain bench: error: {message}" in result.stderr
    assert not (tmp_path / "out").exists() and not (tmp_path / "cache").exists()


LIGGGHTS_TAIL = """\
Loop time of 0.5 on 2 procs for 200 steps with 1992 atoms, finish time Mon Dec 14 2026
    Step    Atoms         KinEng           zmax       contacts
       0     1992              0      0.0220775         1400
     200     1992  1.0e-07        0.0220775         1600
Loop time of 1.25 on 2 procs for 400 steps with 1992 atoms, finish time Mon Dec 14 2026


Pair  time (%) = 0.75 (60)
Bond  time (%) = 0.25 (20)
Neigh time (%) = 0.01 (0.8)
Comm  time (%) = 0.1 (8)
Outpt time (%) = 0.001 (0.08)
Other time (%) = 0.139 (11.12)
"""


def test_parse_liggghts_timing_takes_the_last_run():
    timing = parse_liggghts_timing(LIGGGHTS_TAIL)
    assert timing["loop_time"] == 1.25 and timing["steps"] == 400
    assert timing["nprocs"] == 2 and timing["atoms"] == 1992
    assert timing["breakdown"] == {"pair": 0.75, "bond": 0.25, "neigh": 0.01, "comm": 0.1,
                                   "output": 0.001, "modify": 0.0, "other": 0.139}
    assert mean_contacts(LIGGGHTS_TAIL) == 1500.0


def test_parse_liggghts_timing_refuses_a_log_without_a_finished_run():
    with pytest.raises(UserError, match="no 'Loop time' line"):
        parse_liggghts_timing("LIGGGHTS (Version LIGGGHTS-PUBLIC 3.8.0)\nStep Atoms\n")
