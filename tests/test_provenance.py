"""Every result knows the code that made it: the code version of a checkout (with and without
git), a heap folder of another version refused on --resume, and a sweep that refuses to mix
replicas of two versions unless --allow-mixed (heaps made by study_fakes.FakeHeaps)."""
import json
import shutil
import subprocess
from pathlib import Path

import pandas as pd
import pytest

from flexchain_tools.running import heap

from flexchain_tools.cli import main
from flexchain_tools.core.checkout import REPO_ROOT
from flexchain_tools.running.provenance import MIXED, code_version
from flexchain_tools.studies import replicas
from flexchain_tools.studies.sweep import of_other_versions
from study_fakes import FakeHeaps

OTHER = {"commit": "0" * 40, "clean": True, "fingerprint": "0123456789abcdef"}


def git(folder, *args):
    subprocess.run(["git", "-C", str(folder), "-c", "user.name=t", "-c", "user.email=t@t",
                    *args], check=True, capture_output=True)


@pytest.fixture
def checkout(tmp_path):
    """A copy of the files that make a heap, committed in a git repository of its own."""
    top = tmp_path / "checkout"
    for folder in ("inputs", "src_plugin", "patches"):
        shutil.copytree(REPO_ROOT / folder, top / folder)
    shutil.copytree(REPO_ROOT / "scripts" / "flexchain_tools", top / "scripts" / "flexchain_tools",
                    ignore=shutil.ignore_patterns("__pycache__"))
    (top / "docs").mkdir()
    (top / "docs" / "page.md").write_text("text\n")
    (top / ".gitignore").write_text("log.liggghts\n__pycache__/\n")
    git(top, "init", "-q")
    git(top, "add", ".")
    git(top, "commit", "-q", "-m", "first")
    return top


def test_the_fingerprint_is_the_code_that_makes_a_heap(checkout, tmp_path):
    first = code_version(checkout)
    head = subprocess.run(["git", "-C", str(checkout), "rev-parse", "HEAD"], check=True,
                          capture_output=True, text=True).stdout.strip()
    assert first["commit"] == head and first["clean"] is True
    assert len(first["fingerprint"]) == 16 and int(first["fingerprint"], 16) >= 0
    # a commit that changes only the docs keeps the fingerprint; so does an ignored file
    (checkout / "docs" / "page.md").write_text("other text\n")
    (checkout / "inputs" / "log.liggghts").write_text("a log\n")
    git(checkout, "commit", "-q", "-am", "docs")
    after_docs = code_version(checkout)
    assert after_docs["fingerprint"] == first["fingerprint"] and after_docs["clean"]
    assert after_docs["commit"] != first["commit"]
    # a command that makes no heap: the tree is unclean, the fingerprint the same
    bench = checkout / "scripts" / "flexchain_tools" / "benchmark" / "bench.py"
    bench.write_text(bench.read_text() + "\n# edited\n")
    edited = code_version(checkout)
    assert edited["fingerprint"] == first["fingerprint"] and edited["clean"] is False
    git(checkout, "checkout", "--", ".")
    # a deck, a style, a module the heap imports, a new style file: another fingerprint
    for path in ("inputs/in.heap_pour", "src_plugin/bond_chain_link.cpp",
                 "scripts/flexchain_tools/measure/repose.py"):
        target = checkout / path
        target.write_text(target.read_text() + "\n")
        changed = code_version(checkout)
        assert changed["fingerprint"] != first["fingerprint"] and not changed["clean"], path
        git(checkout, "checkout", "--", path)
    (checkout / "src_plugin" / "bond_new.h").write_text("// new\n")
    assert code_version(checkout)["fingerprint"] != first["fingerprint"]
    (checkout / "src_plugin" / "bond_new.h").unlink()
    # a tarball of the same tree: the same fingerprint, no commit
    tarball = tmp_path / "tarball"
    tarball.mkdir()
    subprocess.run(f"git -C {checkout} archive HEAD | tar -x -C {tarball}", shell=True,
                   check=True)
    (tarball / "scripts" / "flexchain_tools" / "__pycache__").mkdir()
    (tarball / "scripts" / "flexchain_tools" / "__pycache__" / "heap.pyc").write_bytes(b"x")
    assert code_version(tarball) == {"commit": "unknown", "clean": False,
                                     "fingerprint": first["fingerprint"]}


# --- a heap folder of another version ---

@pytest.fixture(scope="module")
def prepared_once(tmp_path_factory):
    out = tmp_path_factory.mktemp("prepared") / "run"
    assert main(["heap", "--protocol", "lift", "--preset", "quick", "--prepare-only",
                 "--out", str(out)]) == 0
    return out


@pytest.fixture
def prepared(prepared_once, tmp_path):
    """A folder that `heap --prepare-only` wrote (a copy of one, for each test)."""
    return Path(shutil.copytree(prepared_once, tmp_path / "run"))


def test_a_prepared_folder_records_the_version_that_prepared_it(prepared):
    assert json.loads((prepared / "case.json").read_text())["code"] == code_version()


def set_code(path, code):
    stored = json.loads(path.read_text())
    if code is None:
        stored.pop("code")
    else:
        stored["code"] = code
    path.write_text(json.dumps(stored))


@pytest.mark.parametrize("code, words", [(OTHER, "fingerprint 0123456789abcdef (commit "
                                                 "000000000000, clean)"),
                                         (None, "no recorded version")])
def test_resume_of_a_folder_another_version_prepared_is_refused(prepared, capsys, monkeypatch,
                                                                code, words):
    set_code(prepared / "case.json", code)
    monkeypatch.setattr(heap, "run_deck", lambda *args: pytest.fail("LIGGGHTS was started"))
    args = ["heap", "--protocol", "lift", "--preset", "quick", "--out", str(prepared),
            "--resume"]
    assert main(args) == 2
    error = capsys.readouterr().err
    assert error.startswith(f"flexchain heap: error: {prepared} was prepared by another code "
                            f"version ({words}) than this one (fingerprint "
                            f"{code_version()['fingerprint']} ")
    assert "--allow-mixed" in error and error.count("\n") == 1
    # --allow-mixed passes the check and starts the deck (here a stand-in that fails)
    monkeypatch.setattr(heap, "run_deck", lambda *args: (False, "stand-in"))
    assert main(args + ["--allow-mixed"]) == 2
    assert "LIGGGHTS stopped: stand-in" in capsys.readouterr().err


def test_resume_of_a_heap_another_version_made_is_refused(prepared, capsys):
    summary = {"status": "complete", "outputs": {}, "code": OTHER,
               "inputs": json.loads((prepared / "case.json").read_text())["case"]}
    (prepared / "summary.json").write_text(json.dumps(summary))
    args = ["heap", "--protocol", "lift", "--preset", "quick", "--out", str(prepared),
            "--resume"]
    assert main(args) == 2
    assert "was made by another code version (fingerprint 0123456789abcdef" in \
        capsys.readouterr().err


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


def test_every_row_names_its_version_and_the_same_version_resumes(tmp_path, fake):
    out = tmp_path / "sweep"
    assert sweep(out, "--chain-length", 1) == 0
    assert sweep(out, "--chain-length", 1, 12) == 0          # the same version: continued
    results = pd.read_csv(out / "results.csv", dtype={"commit": str, "fingerprint": str})
    code = code_version()
    assert len(results) == 6
    assert (results["fingerprint"] == code["fingerprint"]).all()
    assert (results["commit"] == code["commit"]).all()
    assert (results["clean"] == code["clean"]).all()


def test_a_sweep_refuses_replicas_of_another_version_and_names_them(tmp_path, fake, capsys):
    out = tmp_path / "sweep"
    assert sweep(out, "--chain-length", 1, 12) == 0
    set_code(out / "lift-M12-mu0.3-quick" / "seed2" / "summary.json", OTHER)
    before = (out / "results.csv").read_text()
    fake.calls.clear()
    capsys.readouterr()
    assert sweep(out, "--chain-length", 1, 12, 24) == 2
    error = capsys.readouterr().err.splitlines()[-1]   # after the line on the heaps' layout
    assert error.startswith(f"flexchain sweep: error: {out} holds replicas of another code "
                            "version than this one (fingerprint ")
    assert ("lift-M12-mu0.3-quick seed 2 (fingerprint 0123456789abcdef (commit 000000000000, "
            "clean))") in error
    assert "lift-M1-mu0.3-quick" not in error and "--allow-mixed" in error
    assert fake.calls == [] and (out / "results.csv").read_text() == before


def test_rows_from_before_versions_were_recorded_are_of_unknown_version(tmp_path, fake, capsys):
    out = tmp_path / "study"
    assert sweep(out, "--chain-length", 1) == 0
    # a committed study: its rows without the code columns, its run folders gone
    results = pd.read_csv(out / "results.csv").drop(columns=["commit", "clean", "fingerprint"])
    results.to_csv(out / "results.csv", index=False)
    shutil.rmtree(out / "lift-M1-mu0.3-quick")
    capsys.readouterr()
    fake.calls.clear()
    # another case in the same folder would sit beside them in results.csv
    assert sweep(out, "--chain-length", 12) == 2
    assert "lift-M1-mu0.3-quick seeds 1, 2 (no recorded version)" in capsys.readouterr().err
    assert fake.calls == []

    # --allow-mixed keeps them with their own (unknown) version
    assert sweep(out, "--chain-length", 1, 12, "--replicas", 3, "--allow-mixed") == 0
    mixed = pd.read_csv(out / "results.csv", dtype={"commit": str, "fingerprint": str})
    one = mixed[(mixed["chain_length"] == 1) & (mixed["row"] == "replica")].set_index("seed")
    assert one["fingerprint"].isna().tolist() == [True, True, False]
    assert one.loc[3, "fingerprint"] == code_version()["fingerprint"]
    aggregate = mixed[(mixed["chain_length"] == 1) & (mixed["row"] == "aggregate")].iloc[0]
    assert aggregate["fingerprint"] == MIXED["fingerprint"] and aggregate["n_replicas"] == 3
    aggregates = mixed[mixed["row"] == "aggregate"].set_index("chain_length")
    marked = of_other_versions(aggregates, code_version()["fingerprint"])
    assert marked.to_dict() == {1: True, 12: False}
    assert (out / "repose_vs_M.png").is_file()


def test_the_committed_validation_rows_of_an_earlier_deck_are_marked():
    for study, earlier in [("stiffness-M1", True), ("transition", True), ("speed-M1", False),
                           ("beads-M1", False)]:
        rows = pd.read_csv(REPO_ROOT / "docs" / "validation" / study / "results.csv")
        marked = of_other_versions(rows, None)
        assert marked.all() if earlier else not marked.any(), study
