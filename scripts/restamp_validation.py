"""Give the committed rows of a study the run and measure identities of this code, where they are
this code's heaps (docs/validation.md, "Code versions").

    .venv/bin/python scripts/restamp_validation.py docs/validation/<study> [...]

    .venv/bin/python scripts/restamp_validation.py --rerun-np 2 docs/validation/<study>

A replica row made at commit C is re-prepared twice: by C's own `heap --prepare-only` (in a git
worktree of C) and by this code. Both folders get a run identity and a prepared identity (the
variables, data file and meshes alone) from this code's provenance, each with the decks and the
binary's model of the checkout that prepared it. The measure identity of C is
measure/identity.py's, computed with C's own measure_heap. A row whose measure identity is this
code's gets this code's run and measure identities (its commit, clean and any fingerprint stay
as they were: they say what made it)
- when its run identity is this code's: the same inputs, decks and binary; or
- when its prepared inputs are this code's but the decks or the binary changed since, and
  --rerun-np N is given: the study's first such row (the fewest beads) is run again with this
  code on N ranks (the ranks it was made on), and its regime, angle, height and beads lost
  must come out as the row has them to every digit, showing that the changed decks and binary
  make the same heap of the same inputs.
Otherwise the row keeps its version and the report says why. An aggregate row gets its
replicas' set version when all of them were stamped. A row without a commit is of no known
version and is left alone.
"""
import argparse
import functools
import json
import math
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
from flexchain_tools.model.heap_case import case_name
from flexchain_tools.running.deck_runner import deck_of
from flexchain_tools.running.heap import create_run_folder, run_heap
from flexchain_tools.running.provenance import (IDENTITY_COLUMNS, prepared_identity,
                                                run_identity, set_version)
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


# What a rerun must reproduce of a row, to every digit.
RERUN_FIELDS = ("regime", "angle_of_repose_deg", "height_m", "n_beads_lost")


@functools.lru_cache(maxsize=None)
def identities_at(commit: str, case, scratch: Path) -> tuple:
    """(run identity, prepared identity) of the folder that `commit`'s own `heap
    --prepare-only` makes of `case`, with that commit's decks and binary model."""
    tree, out = worktree(commit), scratch / f"{commit[:12]}-{case_name(case)}-seed{case.seed}"
    subprocess.run([sys.executable, "-m", "flexchain_tools", "heap", *heap_options(case),
                    "--prepare-only", "--out", str(out)], cwd=tree, env=environment(tree),
                   check=True, capture_output=True, text=True)
    return _identities(out, tree / "inputs" / f"in.heap_{case.protocol}", tree)


@functools.lru_cache(maxsize=None)
def identities_now(case, scratch: Path) -> tuple:
    """(run identity, prepared identity) of the folder this code prepares of `case`."""
    out = scratch / f"now-{case_name(case)}-seed{case.seed}"
    create_run_folder(case, out)
    return _identities(out, deck_of(case), REPO_ROOT)


def _identities(folder: Path, deck: Path, root: Path) -> tuple:
    variables = json.loads((folder / "case.json").read_text())["prepared"]["variables"]
    return (run_identity(folder, deck, variables, root=root),
            prepared_identity(folder, variables, root=root))


def rerun_reproduces(case, row, nprocs: int, scratch: Path) -> str:
    """Run `case` with this code on `nprocs` ranks; '' if it gives the row's RERUN_FIELDS to
    every digit, else what differs."""
    outputs = run_heap(case, scratch / f"rerun-{case.chain_length}-{case.seed}",
                       nprocs=nprocs)["outputs"]
    differ = [f"{name} {outputs.get(name)!r} (row {row[name]!r})" for name in RERUN_FIELDS
              if not _same(outputs.get(name), row[name])]
    return ", ".join(differ)


def _same(value, recorded) -> bool:
    """Whether a rerun's output equals the row's value (a CSV cell: NaN where it is empty)."""
    missing = recorded is None or (isinstance(recorded, float) and math.isnan(recorded))
    if value is None or missing:
        return value is None and missing
    return type(value)(recorded) == value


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


def restamp(study: Path, scratch: Path, rerun_np=None) -> list:
    """Stamp the rows of `study`'s results.csv that are this code's heaps (module's doc);
    returns a line per replica row: what was found."""
    table = load_results(study)
    for column in IDENTITY_COLUMNS:
        if column not in table:
            table[column] = None
        table[column] = table[column].astype(object)
    report, same_run, same_inputs = [], [], []
    for index, row in table[table["row"] == "replica"].iterrows():
        label = f"{study.name} {Path(str(row['run_dir'])).parent.name} seed {int(row['seed'])}"
        commit = row.get("commit")
        if not isinstance(commit, str) or len(commit) != 40:
            report.append(f"{label}: no commit recorded, left alone")
            continue
        case = case_of_key(grid_key(row), int(row["seed"]))
        run_then, inputs_then = identities_at(commit, case, scratch)
        run_now, inputs_now = identities_now(case, scratch)
        measured = measure_identity_at(commit)
        found = (f"{label}: commit {commit[:12]} prepares run identity {run_then} (inputs "
                 f"{inputs_then}), measure identity {measured}; this code {run_now} (inputs "
                 f"{inputs_now}), {measure_identity()}")
        if measured != measure_identity():
            report.append(f"{found}: another measurement, left alone")
        elif run_then == run_now:
            same_run.append((index, case))
            report.append(f"{found}: the same run, stamped")
        elif inputs_then == inputs_now:
            same_inputs.append((index, case))
            report.append(f"{found}: the same inputs, other decks or binary")
        else:
            report.append(f"{found}: other inputs, left alone")
    stamped = [index for index, _ in same_run]
    if same_inputs and rerun_np:
        index, case = min(same_inputs, key=lambda item: (item[1].n_beads, item[1].seed))
        differ = rerun_reproduces(case, table.loc[index], rerun_np, scratch)
        verdict = (f"reproduced {', '.join(RERUN_FIELDS)} to every digit: the rows of the same "
                   "inputs stamped" if not differ else f"gave other values ({differ}): those "
                   "rows left alone")
        report.append(f"{study.name}: a rerun of {table.loc[index, 'run_dir']} on {rerun_np} "
                      f"rank(s) with this code {verdict}")
        if not differ:
            stamped += [index for index, _ in same_inputs]
    elif same_inputs:
        report.append(f"{study.name}: {len(same_inputs)} row(s) of the same inputs left alone: "
                      "give --rerun-np to check them by a rerun")
    for index in stamped:
        case = case_of_key(grid_key(table.loc[index]), int(table.loc[index, "seed"]))
        table.loc[index, "run_identity"] = identities_now(case, scratch)[0]
        table.loc[index, "measure_identity"] = measure_identity()
    for index, row in table[table["row"] == "aggregate"].iterrows():
        replicas = table[(table["row"] == "replica")
                         & table.apply(lambda r: grid_key(r) == grid_key(row), axis=1)]
        if len(replicas) and set(replicas.index) <= set(stamped):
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
    parser.add_argument("--rerun-np", type=int, metavar="N",
                        help="rerun a row of the same inputs on N ranks to check the decks and "
                             "binary changed since (module's doc)")
    args = parser.parse_args(argv)
    print(f"this code's measure identity: {measure_identity()}")
    with tempfile.TemporaryDirectory(prefix="restamp-") as scratch:
        try:
            for study in args.studies:
                for line in restamp(study, Path(scratch), args.rerun_np):
                    print(line, flush=True)
        finally:
            for tree in TREES:
                subprocess.run(["git", "-C", str(REPO_ROOT), "worktree", "remove", "--force",
                                str(tree)], check=False, capture_output=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
