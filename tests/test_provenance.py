"""Every result knows the code that made it: the run identity (what a heap consumes) and the
measure identity of a prepared case survive a refactor and change with what makes the heap, a
checkout's commit and state, a heap folder of another version refused on --resume, and a sweep
that refuses to mix replicas of two versions unless --allow-mixed (heaps made by
study_fakes.FakeHeaps)."""
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from flexchain_tools.cli import main
from flexchain_tools.core.checkout import REPO_ROOT
from flexchain_tools.measure.identity import measure_identity
from flexchain_tools.running import heap
from flexchain_tools.running.heap import expected_version
from flexchain_tools.running.provenance import (MIXED, checkout_state, run_identity,
                                                _commands, _deck_texts)
from flexchain_tools.studies import replicas
from flexchain_tools.studies.sweep import CODE_NOTE, of_other_versions
from study_fakes import FakeHeaps

OTHER = {"commit": "0" * 40, "clean": True, "run_identity": "0123456789abcdef",
         "measure_identity": "fedcba9876543210"}
CASE = ["--protocol", "lift", "--preset", "quick", "--chain-length", "12", "--seed", "3"]


def git(folder, *args):
    subprocess.run(["git", "-C", str(folder), "-c", "user.name=t", "-c", "user.email=t@t",
                    *args], check=True, capture_output=True)


@pytest.fixture
def checkout(tmp_path):
    """A copy of the checkout's files that prepare and make a heap, committed in a git
    repository of its own."""
    top = tmp_path / "checkout"
    for folder in ("inputs", "src_plugin", "patches", "cmake"):
        shutil.copytree(REPO_ROOT / folder, top / folder)
    shutil.copy(REPO_ROOT / "CMakeLists.txt", top)
    shutil.copytree(REPO_ROOT / "scripts" / "flexchain_tools", top / "scripts" / "flexchain_tools",
                    ignore=shutil.ignore_patterns("__pycache__"))
    (top / "docs").mkdir()
    (top / "docs" / "page.md").write_text("text\n")
    (top / ".gitignore").write_text("log.liggghts\n__pycache__/\n")
    git(top, "init", "-q")
    git(top, "add", ".")
    git(top, "commit", "-q", "-m", "first")
    return top


def prepared_code(top: Path, out: Path) -> dict:
    """The code version that `heap --prepare-only` of CASE records in case.json, run with the
    package and the decks of the checkout `top`."""
    env = {**os.environ, "PYTHONPATH": str(top / "scripts"), "FLEXCHAIN_ROOT": str(top)}
    result = subprocess.run([sys.executable, "-m", "flexchain_tools", "heap", *CASE,
                             "--prepare-only", "--out", str(out)], cwd=top, env=env,
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    return json.loads((out / "case.json").read_text())["code"]


def edit(path: Path, old: str, new: str):
    text = path.read_text()
    assert old in text, (path, old)
    path.write_text(text.replace(old, new, 1))


def test_the_identities_survive_a_refactor_and_follow_what_makes_the_heap(checkout, tmp_path):
    first = prepared_code(checkout, tmp_path / "first")
    assert first == {**checkout_state(checkout), "run_identity": first["run_identity"],
                     "measure_identity": first["measure_identity"]}
    assert re.fullmatch("[0-9a-f]{16}", first["run_identity"])
    assert first["clean"] is True and first["commit"] != "unknown"
    package = checkout / "scripts" / "flexchain_tools"
    # a refactor: a comment and a renamed function in modules that heap imports, a moved
    # module, a deck's comment: the same identities, an unclean tree
    edit(package / "model" / "chain_builder.py", "import math", "# a comment\nimport math")
    for module in ("running/heap_prepare.py", "model/heap_case.py"):
        text = (package / module).read_text()
        (package / module).write_text(re.sub(r"\bcone_radius\b", "radius_of_cone", text))
    shutil.move(package / "core" / "atomic.py", package / "core" / "whole_files.py")
    for path in package.rglob("*.py"):
        text = path.read_text()
        path.write_text(text.replace("flexchain_tools.core.atomic", "flexchain_tools.core.whole_files"))
    edit(checkout / "inputs" / "heap_start.in", "units          si",
         "# a new comment\nunits          si   # and another")
    refactored = prepared_code(checkout, tmp_path / "refactored")
    assert refactored["run_identity"] == first["run_identity"]
    assert refactored["measure_identity"] == first["measure_identity"]
    assert refactored["clean"] is False
    # one value of the settings, one command of a deck: another run identity, the same
    # measurement
    for path, old, new in [(checkout / "inputs" / "model.settings", "index 140.0", "index 141.0"),
                           (checkout / "inputs" / "heap_output.in", "thermo_modify  norm no",
                            "thermo_modify  flush yes norm no")]:
        edit(path, old, new)
        changed = prepared_code(checkout, tmp_path / path.name)
        assert changed["run_identity"] != first["run_identity"], path
        assert changed["measure_identity"] == first["measure_identity"], path
        edit(path, new, old)
    # a style of the binary: another run identity
    edit(checkout / "src_plugin" / "bond_chain_link.cpp", "#include", "// changed\n#include")
    assert prepared_code(checkout, tmp_path / "style")["run_identity"] != first["run_identity"]
    edit(checkout / "src_plugin" / "bond_chain_link.cpp", "// changed\n#include", "#include")
    # a threshold of the measurement: another measure identity only
    edit(package / "measure" / "repose.py", "max_pile_plateau: float = 0.45",
         "max_pile_plateau: float = 0.46")
    threshold = prepared_code(checkout, tmp_path / "threshold")
    assert threshold["run_identity"] == first["run_identity"]
    assert threshold["measure_identity"] != first["measure_identity"]


@pytest.mark.parametrize("deck,after_checks", [
    ("in.heap_lift", {"nothing.in"}), ("in.heap_pour", {"nothing.in"}),
    ("in.heap_funnel", {"nothing.in", "funnel_rise.in"})])
def test_an_include_named_by_a_decks_own_variable_counts(deck, after_checks):
    """run_until_rest.in includes ${after_check}, which the driver does not set: each value the
    decks give it is read (the funnel's funnel_rise.in, the default nothing.in)."""
    inputs = REPO_ROOT / "inputs"
    names = {Path(name).name for name, _ in _deck_texts(inputs / deck, {"inputs": inputs})}
    assert "run_until_rest.in" in names
    assert names & {"nothing.in", "funnel_rise.in"} == after_checks


def test_the_deck_text_that_counts_is_its_commands():
    text = 'print "a # in quotes" # a comment\n\n# only a comment\nrun 10   \n'
    assert _commands(text) == 'print "a # in quotes"\nrun 10'


def test_a_checkout_without_git_has_no_commit(checkout, tmp_path):
    head = subprocess.run(["git", "-C", str(checkout), "rev-parse", "HEAD"], check=True,
                          capture_output=True, text=True).stdout.strip()
    assert checkout_state(checkout) == {"commit": head, "clean": True}
    (checkout / "docs" / "page.md").write_text("other text\n")   # docs do not count
    assert checkout_state(checkout)["clean"] is True
    tarball = tmp_path / "tarball"
    tarball.mkdir()
    subprocess.run(f"git -C {checkout} archive HEAD | tar -x -C {tarball}", shell=True,
                   check=True)
    assert checkout_state(tarball) == {"commit": "unknown", "clean": False}


# --- a heap folder of another version ---

# The prepared heap of these tests: the quick lift at the studies' mu (given, so that a new
# calibrated default does not change the case)
QUICK_LIFT = ["heap", "--protocol", "lift", "--preset", "quick", "--mu", "0.3"]


@pytest.fixture(scope="module")
def prepared_once(tmp_path_factory):
    out = tmp_path_factory.mktemp("prepared") / "run"
    assert main([*QUICK_LIFT, "--prepare-only", "--out", str(out)]) == 0
    return out


@pytest.fixture
def prepared(prepared_once, tmp_path):
    """A folder that `heap --prepare-only` wrote (a copy of one, for each test)."""
    return Path(shutil.copytree(prepared_once, tmp_path / "run"))


def test_a_prepared_folder_records_the_version_of_its_run(prepared):
    from flexchain_tools.model.heap_case import make_case
    code = json.loads((prepared / "case.json").read_text())["code"]
    assert code == expected_version(make_case("lift", 12, 0.3, "quick"))
    assert code["measure_identity"] == measure_identity()
    variables = json.loads((prepared / "case.json").read_text())["prepared"]["variables"]
    assert code["run_identity"] == run_identity(prepared, REPO_ROOT / "inputs" / "in.heap_lift",
                                                variables)
    # another seed is another run: other chains, another run identity
    other = expected_version(make_case("lift", 12, 0.3, "quick", seed=2))
    assert other["run_identity"] != code["run_identity"]
    assert other["measure_identity"] == code["measure_identity"]


def set_code(path, code):
    stored = json.loads(path.read_text())
    if code is None:
        stored.pop("code")
    else:
        stored["code"] = code
    path.write_text(json.dumps(stored))


def own_code(prepared):
    return json.loads((prepared / "case.json").read_text())["code"]


@pytest.mark.parametrize("code, words", [(OTHER, "run identity 0123456789abcdef, measure "
                                                 "identity fedcba9876543210 (commit "
                                                 "000000000000, clean)"),
                                         (None, "no recorded version")])
def test_resume_of_a_folder_another_version_prepared_is_refused(prepared, capsys, monkeypatch,
                                                                code, words):
    own = own_code(prepared)
    set_code(prepared / "case.json", code)
    monkeypatch.setattr(heap, "run_deck", lambda *args: pytest.fail("LIGGGHTS was started"))
    args = [*QUICK_LIFT, "--out", str(prepared), "--resume"]
    assert main(args) == 2
    error = capsys.readouterr().err
    assert error.startswith(f"flexchain heap: error: {prepared} was prepared by another code "
                            f"version ({words}) than this one (run identity "
                            f"{own['run_identity']}, measure identity {own['measure_identity']} ")
    assert "--allow-mixed" in error and error.count("\n") == 1
    # --allow-mixed passes the check and starts the deck (here a stand-in that fails)
    monkeypatch.setattr(heap, "run_deck", lambda *args: (False, "stand-in"))
    assert main(args + ["--allow-mixed"]) == 2
    assert "LIGGGHTS stopped: stand-in" in capsys.readouterr().err


def test_resume_follows_the_decks_that_the_run_reads(prepared, capsys, monkeypatch):
    """A folder prepared by this code, continued with a deck changed since: another run."""
    monkeypatch.setattr(heap, "run_deck", lambda *args: pytest.fail("LIGGGHTS was started"))
    recorded = own_code(prepared)
    set_code(prepared / "case.json", {**recorded, "run_identity": "1" * 16})
    args = [*QUICK_LIFT, "--out", str(prepared), "--resume"]
    assert main(args) == 2
    assert "was prepared by another code version (run identity 1111111111111111" in \
        capsys.readouterr().err


def test_resume_of_a_heap_another_version_made_is_refused(prepared, capsys):
    stored = json.loads((prepared / "case.json").read_text())
    summary = {"status": "complete", "outputs": {}, "code": OTHER,
               "inputs": {**stored["case"], "variables": stored["prepared"]["variables"]}}
    (prepared / "summary.json").write_text(json.dumps(summary))
    args = [*QUICK_LIFT, "--out", str(prepared), "--resume"]
    assert main(args) == 2
    assert "was made by another code version (run identity 0123456789abcdef" in \
        capsys.readouterr().err
    summary["code"] = own_code(prepared)           # the same version: its summary is returned
    (prepared / "summary.json").write_text(json.dumps(summary))
    from flexchain_tools.model.heap_case import make_case
    assert heap.run_heap(make_case("lift", 12, 0.3, "quick"), prepared, resume=True) == summary


# --- sweeps ---

def response(case):
    return {"regime": "pile", "angle": 25.0 + case.chain_length + case.seed}


@pytest.fixture
def fake(monkeypatch):
    heaps = FakeHeaps(response)
    monkeypatch.setattr(replicas, "run_heap", heaps)
    return heaps


def sweep(out, *options):
    return main(["sweep", "--protocol", "lift", "--preset", "quick", "--replicas", "2",
                 "--out", str(out), *map(str, options)])


def read(out):
    return pd.read_csv(out / "results.csv", dtype={"commit": str, "run_identity": str,
                                                   "measure_identity": str})


def test_every_row_names_its_version_and_the_same_version_resumes(tmp_path, fake):
    from flexchain_tools.model.heap_case import make_case
    out = tmp_path / "sweep"
    assert sweep(out, "--chain-length", 1) == 0
    assert sweep(out, "--chain-length", 1, 12) == 0          # the same version: continued
    results = read(out)
    assert len(results) == 6
    replica_rows = results[results["row"] == "replica"]
    for _, row in replica_rows.iterrows():
        code = expected_version(make_case("lift", int(row["chain_length"]), 0.3, "quick",
                                          seed=int(row["seed"])))
        assert row["run_identity"] == code["run_identity"]
        assert row["measure_identity"] == code["measure_identity"] == measure_identity()
        assert row["commit"] == code["commit"] and row["clean"] == code["clean"]
    assert replica_rows["run_identity"].nunique() == 4       # every replica its own run
    assert "code_note" not in results


def test_a_sweep_refuses_replicas_of_another_version_and_names_them(tmp_path, fake, capsys):
    out = tmp_path / "sweep"
    assert sweep(out, "--chain-length", 1, 12) == 0
    set_code(out / "lift-M12-mu0.3-quick" / "seed2" / "summary.json", OTHER)
    before = (out / "results.csv").read_text()
    fake.calls.clear()
    capsys.readouterr()
    assert sweep(out, "--chain-length", 1, 12, 24) == 2
    error = capsys.readouterr().err.splitlines()[-1]   # after the line on the heaps' layout
    assert error.startswith(f"flexchain sweep: error: {out} holds replicas that this code "
                            "would not make the same way (another run or measure identity): ")
    assert ("lift-M12-mu0.3-quick seed 2 (run identity 0123456789abcdef, measure identity "
            "fedcba9876543210 (commit 000000000000, clean))") in error
    assert "lift-M1-mu0.3-quick" not in error and "--allow-mixed" in error
    assert fake.calls == [] and (out / "results.csv").read_text() == before


def test_rows_from_before_identities_were_recorded_are_of_unknown_version(tmp_path, fake,
                                                                          capsys):
    out = tmp_path / "study"
    assert sweep(out, "--chain-length", 1) == 0
    # a committed study: its rows without the code columns, its run folders gone
    results = pd.read_csv(out / "results.csv").drop(
        columns=["commit", "clean", "run_identity", "measure_identity"])
    results.to_csv(out / "results.csv", index=False)
    shutil.rmtree(out / "lift-M1-mu0.3-quick")
    capsys.readouterr()
    fake.calls.clear()
    # another case in the same folder would sit beside them in results.csv
    assert sweep(out, "--chain-length", 12) == 2
    assert "lift-M1-mu0.3-quick seeds 1, 2 (no recorded version)" in capsys.readouterr().err
    assert fake.calls == []

    # --allow-mixed keeps them with their own (unknown) version, and a note
    assert sweep(out, "--chain-length", 1, 12, "--replicas", 3, "--allow-mixed") == 0
    mixed = read(out)
    one = mixed[(mixed["chain_length"] == 1) & (mixed["row"] == "replica")].set_index("seed")
    assert one["run_identity"].isna().tolist() == [True, True, False]
    assert one["code_note"].tolist()[:2] == [CODE_NOTE, CODE_NOTE]
    assert pd.isna(one.loc[3, "code_note"])
    aggregate = mixed[(mixed["chain_length"] == 1) & (mixed["row"] == "aggregate")].iloc[0]
    assert aggregate["run_identity"] == MIXED["run_identity"] and aggregate["n_replicas"] == 3
    aggregates = mixed[mixed["row"] == "aggregate"].set_index("chain_length")
    assert of_other_versions(aggregates).to_dict() == {1: True, 12: False}
    assert (out / "repose_vs_M.png").is_file()


def test_the_committed_validation_rows_of_an_earlier_deck_are_marked():
    for study, earlier in [("stiffness-M1", True), ("transition", True), ("speed-M1", True),
                           ("beads-M1", True)]:
        rows = pd.read_csv(REPO_ROOT / "docs" / "validation" / study / "results.csv")
        marked = of_other_versions(rows)
        assert marked.all() if earlier else not marked.any(), study
