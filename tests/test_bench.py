"""`scripts/flexchain bench`: the smoke run (every case ran and produced numbers; no timing is
asserted), the packing cache, bad input, and the summary, ratios and verdicts on made-up runs."""
import json
import math
import os
import subprocess

import pandas as pd
import pytest

from flexchain_tools.benchmark.bench import (BREAKDOWN, CASES, LAMMPS_LINKS, Bench, BenchOptions,
                                             format_report, missed_targets, summary_table,
                                             target_ratios, verdict)
from flexchain_tools.benchmark.bench_packing import Packing
from flexchain_tools.model.chain_builder import Box, build_chains, write_data_file
from flexchain_tools.running.liggghts import REPO_ROOT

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
    # short runs on a shared machine may miss a target: the exit status must say whether they did
    missed = "NOT met" in result.stdout
    assert result.returncode == (1 if missed else 0), result.stdout[-2000:] + result.stderr[-3000:]
    assert ("target(s) not met" in result.stderr) == missed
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
    assert bond["lammps-lepton"].min() > 0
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
            "chains / lammps-lepton throughput, np 1", "chains / lammps-lepton throughput, np 2",
            "chains: np 2 / np 1 throughput"} <= names
    assert all(math.isfinite(r["value"]) and r["value"] > 0 for r in report["ratios"])
    # the printed table has a row per case and rank count, and the ratios with their targets
    rows = [line.split()[:2] for line in result.stdout.splitlines()]
    for case in CASES:
        assert [case, "1"] in rows and [case, "2"] in rows, case
    assert "chains / lammps throughput, np 1:" in result.stdout and "target >= 1.5" in result.stdout
    assert "chains / lammps-lepton throughput, np 2:" in result.stdout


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


@pytest.mark.parametrize("case", sorted(LAMMPS_LINKS))
def test_a_lammps_case_runs_and_reports_bead_steps_per_second(tmp_path, case):
    """Each LAMMPS case (table and lepton links) through Bench on 240 beads of unsettled chains,
    one short run on 1 rank: it finishes, its timing is read, and the summary and the printed
    table carry its bead-steps/s (no timing is judged)."""
    chains = build_chains(n_chains=10, chain_length=24, container=Box(0.02, 0.02, 0.08), seed=3)
    (tmp_path / "packing").mkdir()
    write_data_file(chains, tmp_path / "packing" / "packing.data")
    packing = Packing(tmp_path / "packing", beads=240, chains=10, chain_length=24,
                      half_width=0.01, height=0.08, kinetic_energy=0.0)
    options = BenchOptions(steps=100, warmup=20, repeats=1, nprocs=(1,), cases=(case,))
    bench = Bench({"chains": packing}, options, tmp_path / "out", log=lambda message: None)
    bench.run()
    (result,) = bench.results
    assert (result.case, result.nprocs, result.atoms, result.steps) == (case, 1, 240, 100)
    assert math.isfinite(result.bead_steps_per_second) and result.bead_steps_per_second > 0
    assert result.breakdown["bond"] > 0          # the links and angles were computed
    assert "22 Jul 2025" in bench.versions["lammps"]
    report = bench.write("test")
    (row,) = report["summary"]
    assert row["bead_steps_per_s"] == pytest.approx(result.bead_steps_per_second)
    (line,) = [line for line in format_report(report).splitlines() if line.startswith(case + " ")]
    assert float(line.split()[4]) == pytest.approx(result.bead_steps_per_second, rel=1e-3)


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


# --- the tables and the verdict, on made-up runs with known medians ----------------------------

# bead-steps/s and Pair seconds of the three repeats of each case and rank count; the medians
# (marked) are what the summary must give, whatever the order and the outliers.
MADE_UP = {
    ("chains", 1): ([6e6, 100e6, 7e6], [1.0, 0.5, 3.0]),        # median 7e6, pair 1.0
    ("chains", 2): ([13e6, 11e6, 12e6], [0.6, 0.5, 0.4]),       # 12e6, 0.5
    ("unlinked", 1): ([7.5e6, 7e6, 8e6], [0.9, 0.9, 0.9]),      # 7.5e6
    ("unlinked", 2): ([14e6, 14e6, 14e6], [0.5, 0.5, 0.5]),     # 14e6
    ("stock", 1): ([5e6, 5e6, 5e6], [0.8, 0.7, 0.9]),           # 5e6, pair 0.8
    ("stock", 2): ([9e6, 9e6, 9e6], [0.4, 0.4, 0.4]),           # 9e6, 0.4
    ("lammps", 1): ([4e6, 3e6, 5e6], [1.0, 1.0, 1.0]),          # 4e6
    ("lammps", 2): ([10e6, 10e6, 10e6], [1.0, 1.0, 1.0]),       # 10e6
    ("lammps-lepton", 1): ([6e6, 4.5e6, 5e6], [1.2, 1.1, 1.0]), # 5e6
    ("lammps-lepton", 2): ([6e6, 7e6, 8e6], [1.0, 1.0, 1.0]),   # 7e6
}


def made_up_runs():
    rows = []
    for (case, n), (throughputs, pair_times) in reversed(MADE_UP.items()):
        for repeat, (throughput, pair) in enumerate(zip(throughputs, pair_times), start=1):
            row = {"case": case, "np": n, "repeat": repeat, "atoms": 1000, "steps": 2000,
                   "loop_time_s": 1000 * 2000 / throughput, "contact_pairs": 1500.0,
                   "bead_steps_per_s": throughput, "peak_rss_mb": 50.0 + repeat}
            row.update({f"{name}_s": 0.01 for name in BREAKDOWN})
            row["pair_s"] = pair
            rows.append(row)
    return pd.DataFrame(rows)


def test_the_summary_holds_the_medians_in_case_order():
    summary = summary_table(made_up_runs())
    assert list(zip(summary["case"], summary["np"])) == [(c, n) for c in CASES for n in (1, 2)]
    assert (summary["repeats"] == 3).all() and (summary["peak_rss_mb"] == 52.0).all()
    medians = dict(zip(zip(summary["case"], summary["np"]), summary["bead_steps_per_s"]))
    assert medians == {("chains", 1): 7e6, ("chains", 2): 12e6, ("unlinked", 1): 7.5e6,
                       ("unlinked", 2): 14e6, ("stock", 1): 5e6, ("stock", 2): 9e6,
                       ("lammps", 1): 4e6, ("lammps", 2): 10e6,
                       ("lammps-lepton", 1): 5e6, ("lammps-lepton", 2): 7e6}
    # touching-pair steps per second of Pair time: 1500 pairs * 2000 steps / median Pair time
    contact = summary.set_index(["case", "np"])["contact_steps_per_pair_s"]
    assert contact[("chains", 1)] == pytest.approx(3e6)
    assert contact[("stock", 1)] == pytest.approx(3.75e6)


def test_the_ratios_and_their_verdicts():
    summary = summary_table(made_up_runs())
    ratios = {r["ratio"]: (r["value"], r["target"])
              for r in target_ratios(summary, (1, 2), CASES)}
    expected = {
        "chains / unlinked throughput, np 1": (7 / 7.5, 0.90),
        "chains / unlinked throughput, np 2": (12 / 14, 0.90),
        "chains / stock contact throughput (per touching pair), np 1": (0.8, 0.95),
        "chains / stock contact throughput (per touching pair), np 2": (0.8, 0.95),
        "unlinked / stock contact throughput (per touching pair), np 1": (0.8 / 0.9, None),
        "unlinked / stock contact throughput (per touching pair), np 2": (0.8, None),
        "chains / lammps throughput, np 1": (1.75, 1.5),
        "chains / lammps throughput, np 2": (1.2, 1.5),
        "chains / lammps-lepton throughput, np 1": (1.4, 1.5),
        "chains / lammps-lepton throughput, np 2": (12 / 7, 1.5),
        "chains: np 2 / np 1 throughput": (12 / 7, 1.8),
        "unlinked: np 2 / np 1 throughput": (14 / 7.5, None),
        "stock: np 2 / np 1 throughput": (1.8, None),
        "lammps: np 2 / np 1 throughput": (2.5, None),
        "lammps-lepton: np 2 / np 1 throughput": (1.4, None),
    }
    assert ratios.keys() == expected.keys()
    for name, (value, target) in expected.items():
        assert ratios[name][0] == pytest.approx(value) and ratios[name][1] == target, name

    report = {"summary": summary.to_dict(orient="records"),
              "ratios": target_ratios(summary, (1, 2), CASES)}
    lines = format_report(report).splitlines()
    printed = {name: line[len(name) + 2:] for name in ratios for line in lines
               if line.startswith(f"{name}: ")}
    assert printed["chains / unlinked throughput, np 1"] == "0.933  (target >= 0.9: met)"
    assert printed["chains / unlinked throughput, np 2"] == "0.857  (target >= 0.9: NOT met)"
    assert printed["chains / lammps throughput, np 2"] == "1.200  (target >= 1.5: NOT met)"
    # ours must beat both LAMMPS cases: each ratio is judged on its own
    assert printed["chains / lammps throughput, np 1"] == "1.750  (target >= 1.5: met)"
    assert printed["chains / lammps-lepton throughput, np 1"] == "1.400  (target >= 1.5: NOT met)"
    assert printed["chains / lammps-lepton throughput, np 2"] == "1.714  (target >= 1.5: met)"
    assert printed["chains: np 2 / np 1 throughput"] == "1.714  (target >= 1.8: NOT met)"
    assert printed["stock: np 2 / np 1 throughput"] == "1.800"


def test_the_ratios_short_of_their_targets_are_the_ones_printed_as_not_met():
    ratios = target_ratios(summary_table(made_up_runs()), (1, 2), CASES)
    missed = {r["ratio"] for r in missed_targets(ratios)}
    assert missed == {"chains / unlinked throughput, np 2",
                      "chains / stock contact throughput (per touching pair), np 1",
                      "chains / stock contact throughput (per touching pair), np 2",
                      "chains / lammps throughput, np 2", "chains / lammps-lepton throughput, np 1",
                      "chains: np 2 / np 1 throughput"}
    assert missed == {r["ratio"] for r in ratios if "NOT met" in verdict(r["value"], r["target"])}
    # a ratio exactly at its target is met; one without a target is never missed
    assert missed_targets([{"ratio": "a", "value": 1.5, "target": 1.5},
                           {"ratio": "b", "value": 0.1, "target": None}]) == []


def test_a_ratio_at_its_target_is_met_and_a_missing_case_gives_no_ratio():
    assert verdict(1.5, 1.5) == "  (target >= 1.5: met)"
    assert verdict(1.4999, 1.5) == "  (target >= 1.5: NOT met)"
    assert verdict(0.1, None) == ""
    runs = made_up_runs()
    summary = summary_table(runs[~runs["case"].isin(LAMMPS_LINKS)])
    names = [r["ratio"] for r in target_ratios(summary, (1,), ("chains", "unlinked", "stock"))]
    assert names == ["chains / unlinked throughput, np 1",
                     "chains / stock contact throughput (per touching pair), np 1",
                     "unlinked / stock contact throughput (per touching pair), np 1"]
