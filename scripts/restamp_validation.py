"""Give the committed rows of a study the run and measure identities of this code, where they are
this code's heaps (docs/validation.md, "Code versions of the committed studies").

    .venv/bin/python scripts/restamp_validation.py docs/validation/<study> [...]

A replica row made at commit C is re-prepared twice: by C's own `heap --prepare-only` (in a git
worktree of C) and by this code (running.heap.expected_version). Both folders get a run
identity from this code's provenance.run_identity, each with the decks and the binary's model
of the checkout that prepared it. The measure identity of C is measure/identity.py's, computed
with C's own measure_heap. When both identities agree with this code's, the row gets them (its
commit, clean and any fingerprint stay as they were: they say what made it); otherwise it keeps
its version and the table says why. An aggregate row gets its replicas' set version when all of
them were stamped. A row without a commit is of no known version and is left alone.
"""
import argparse
import functools
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path


from flexchain_tools.core.atomic import atomic_path
from flexchain_tools.core.checkout import REPO_ROOT
from flexchain_tools.measure import identity
from flexchain_tools.measure.identity import measure_identity
from flexchain_tools.measure.run_folder import load_results
from flexchain_tools.running.heap import expected_version
from flexchain_tools.running.provenance import IDENTITY_COLUMNS, run_identity, set_version
from flexchain_tools.running.slurm_array import heap_options
from flexchain_tools.studies.sweep import grid_key, case_of_key

TREES = []      # the worktrees made, removed when the script ends


@functools.lru_cache(maxsize=None)
def worktree(commit: str) -> Path:
    """A git worktree of `commit` in a temporary folder."""
    folder = Path(tempfile.mkdtemp(prefix=f"restamp-{commit[:12]}-"))
    subprocess.run(["git", "-C", str(REPO_ROOT), "worktree", "add", "--detach", "-f",
                    str(folder), commit], check=True, capture_output=True)
    TREES.append(folder)
    return folder


def environment(tree: Path) -> dict:
    return {**os.environ, "PYTHONPATH": str(tree / "scripts"), "FLEXCHAIN_ROOT": str(tree)}


def identity_at(commit: str, case, scratch: Path) -> str:
    """The run identity of the folder that `commit`'s own `heap --prepare-only` makes of
    `case`, with that commit's decks and binary model."""
    tree, out = worktree(commit), scratch / f"{commit[:12]}-{case.chain_length}-{case.seed}"
    subprocess.run([sys.executable, "-m", "flexchain_tools", "heap", *heap_options(case),
                    "--prepare-only", "--out", str(out)], cwd=tree, env=environment(tree),
                   check=True, capture_output=True, text=True)
    variables = json.loads((out / "case.json").read_text())["prepared"]["variables"]
    return run_identity(out, tree / "inputs" / f"in.heap_{case.protocol}", variables, root=tree)


@functools.lru_cache(maxsize=None)
def measure_identity_at(commit: str) -> str:
    """measure/identity.py's identity, computed with `commit`'s own measure_heap (its module
    was flexchain_tools.repose before the package had layers)."""
    tree = worktree(commit)
    layered = (tree / "scripts" / "flexchain_tools" / "measure" / "repose.py").is_file()
    source = Path(identity.__file__).read_text()
    if not layered:
        source = source.replace("from flexchain_tools.measure.repose import",
                                "from flexchain_tools.repose import")
    result = subprocess.run([sys.executable, "-c", source + "\nprint(measure_identity())"],
                            cwd=tree, env=environment(tree), check=True, capture_output=True,
                            text=True)
    return result.stdout.strip()


def restamp(study: Path, scratch: Path) -> list:
    """Stamp the rows of `study`'s results.csv that are this code's heaps; returns a line per
    replica row: what was found."""
    table = load_results(study)
    for column in IDENTITY_COLUMNS:
        if column not in table:
            table[column] = None
        table[column] = table[column].astype(object)
    report, stamped = [], {}
    for index, row in table[table["row"] == "replica"].iterrows():
        label = f"{study.name} {Path(str(row['run_dir'])).parent.name} seed {int(row['seed'])}"
        commit = row.get("commit")
        if not isinstance(commit, str) or len(commit) != 40:
            report.append(f"{label}: no commit recorded, left alone")
            continue
        case = case_of_key(grid_key(row), int(row["seed"]))
        now = expected_version(case)
        then = identity_at(commit, case, scratch)
        measured = measure_identity_at(commit)
        if then != now["run_identity"] or measured != now["measure_identity"]:
            report.append(f"{label}: commit {commit[:12]} prepares run identity {then} and "
                          f"measures {measured}, this code {now['run_identity']} and "
                          f"{now['measure_identity']}: left alone")
            continue
        table.loc[index, "run_identity"] = now["run_identity"]
        table.loc[index, "measure_identity"] = now["measure_identity"]
        stamped.setdefault(grid_key(row), []).append(index)
        report.append(f"{label}: commit {commit[:12]} prepares this code's run identity {then}, "
                      f"measure identity {measured}: stamped")
    for index, row in table[table["row"] == "aggregate"].iterrows():
        replicas = table[(table["row"] == "replica")
                         & table.apply(lambda r: grid_key(r) == grid_key(row), axis=1)]
        if len(replicas) and set(replicas.index) == set(stamped.get(grid_key(row), [])):
            version = set_version([{**r[["commit", "run_identity", "measure_identity"]],
                                    "clean": str(r["clean"]) == "True"}
                                   for _, r in replicas.sort_values("seed").iterrows()])
            table.loc[index, "run_identity"] = version["run_identity"]
            table.loc[index, "measure_identity"] = version["measure_identity"]
    with atomic_path(study / "results.csv") as path:
        table.to_csv(path, index=False)
    return report


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("studies", nargs="+", type=Path)
    args = parser.parse_args(argv)
    print(f"this code's measure identity: {measure_identity()}")
    with tempfile.TemporaryDirectory(prefix="restamp-") as scratch:
        try:
            for study in args.studies:
                for line in restamp(study, Path(scratch)):
                    print(line, flush=True)
        finally:
            for tree in TREES:
                subprocess.run(["git", "-C", str(REPO_ROOT), "worktree", "remove", "--force",
                                str(tree)], check=False, capture_output=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
