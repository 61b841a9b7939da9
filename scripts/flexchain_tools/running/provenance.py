"""The version of the code that made a heap, from what the run consumes.

A heap's `code` (case.json, summary.json, every results.csv row) has four fields:
- `run_identity`: 16 hex digits of the SHA-256 over what determines the heap:
  - the deck and every file it includes, the settings among them, with LIGGGHTS's comments and
    blank lines left out (LIGGGHTS ignores them);
  - the deck's variables (deck.vars), with the checkout's inputs/ folder written `inputs`;
  - every file of the run folder that a variable names: the data file (without its title line,
    which read_data skips) and the wall meshes;
  - the model inside the LIGGGHTS binary: src_plugin/, patches/, CMakeLists.txt and cmake/
    (which pins the LIGGGHTS source tarball by its SHA-256).
- `measure_identity`: the measurement that turns final.dump into the row (measure/identity.py).
- `commit` and `clean` (no uncommitted change under inputs/, src_plugin/, patches/, scripts/),
  for the record only: two heaps are of one version when both identities agree, whatever the
  commit. A refactor of the Python code that prepares the same files keeps the identities.
"""
import functools
import hashlib
import json
import re
import subprocess
from pathlib import Path

from flexchain_tools.core.checkout import INPUTS, REPO_ROOT
from flexchain_tools.measure.identity import measure_identity

IDENTITY_DIGITS = 16
# The checkout's files that make the LIGGGHTS binary's model: (path, a folder taken whole).
MODEL_SOURCES = (("src_plugin", True), ("patches", True), ("CMakeLists.txt", False),
                 ("cmake", True))
# Where an uncommitted change makes a tree unclean.
CLEAN_PATHS = ("inputs", "src_plugin", "patches", "scripts")
IDENTITY_COLUMNS = ("run_identity", "measure_identity")
# The columns of a results.csv row that name the code version of the row.
CODE_COLUMNS = ("commit", "clean", *IDENTITY_COLUMNS)
UNKNOWN_COMMIT = "unknown"
# The version of a record made by runs of different versions (or of one that recorded none).
MIXED = {"commit": "mixed", "clean": False, "run_identity": "mixed", "measure_identity": "mixed"}
INCLUDE = re.compile(r"^\s*include\s+(\S+)", re.MULTILINE)
VARIABLE = re.compile(r"\$\{(\w+)\}")
DEFINITION = re.compile(r"^\s*variable\s+(\w+)\s+(?:index|string)\s+(\S+)", re.MULTILINE)


def code_version(run_dir, deck, variables) -> dict:
    """The code version of the run that `deck` makes in `run_dir` with `variables` (the deck's
    -var values, as deck.vars holds them): see the module's doc."""
    return {**checkout_state(), "run_identity": run_identity(run_dir, deck, variables),
            "measure_identity": measure_identity()}


def run_identity(run_dir, deck, variables, root=REPO_ROOT) -> str:
    """The run identity (module's doc) of the run of `deck` in `run_dir` with `variables`, by
    the decks and the binary's model of the checkout at `root`."""
    digest, inputs = hashlib.sha256(), Path(root) / "inputs"
    for name, text in _deck_texts(Path(deck), variables):
        _add(digest, f"deck {_portable(name, inputs)}", text.encode())
    _add(digest, "prepared", prepared_identity(run_dir, variables, root).encode())
    _add(digest, "model", model_identity(Path(root)).encode())
    return digest.hexdigest()[:IDENTITY_DIGITS]


def prepared_identity(run_dir, variables, root=REPO_ROOT) -> str:
    """The part of the run identity that the run folder holds: the deck's variables (with the
    checkout's inputs/ written `inputs`) and the files of `run_dir` that they name (the data
    file without its title line, the meshes). Two folders with the same prepared identity give
    the same heap with the same decks and binary."""
    run_dir, digest, inputs = Path(run_dir), hashlib.sha256(), Path(root) / "inputs"
    vars_text = json.dumps({k: _portable(str(v), inputs) for k, v in sorted(variables.items())})
    _add(digest, "variables", vars_text.encode())
    for name, value in sorted(variables.items()):
        path = run_dir / str(value)
        if not Path(str(value)).is_absolute() and path.is_file():
            content = path.read_bytes()
            if path.suffix == ".data":           # read_data skips the title line
                content = content.split(b"\n", 1)[-1]
            _add(digest, f"file {name}", content)
    return digest.hexdigest()[:IDENTITY_DIGITS]


def _add(digest, label: str, content: bytes):
    digest.update(label.encode() + b"\0" + hashlib.sha256(content).digest())


def _portable(value: str, inputs=INPUTS) -> str:
    """A variable's value with the checkout's inputs/ folder written as `inputs`."""
    return value.replace(str(inputs), "inputs")


def _deck_texts(deck: Path, variables):
    """(name, text without comments and blank lines) of the deck and of every file it includes,
    in the order they are met; ${name} in an include's path takes the variable's value, or, for
    a variable that the driver does not set, each value that the decks read so far give it
    (`variable NAME index|string VALUE`: run_until_rest.in's after_check), every one counted."""
    seen, pending, defined = [], [deck], {}
    while pending:
        path = pending.pop(0)
        if path in seen:
            continue
        seen.append(path)
        text = _commands(path.read_text())
        yield str(path), text
        for name, value in DEFINITION.findall(text):
            defined.setdefault(name, []).append(value)
        for target in INCLUDE.findall(text):
            for resolved in _resolved(target, variables, defined):
                pending.append(Path(resolved) if Path(resolved).is_absolute()
                               else deck.parent / resolved)


def _resolved(target: str, variables, defined, depth=0):
    """Every path that `target` names: ${name} by the driver's value, else by each of the decks'."""
    match = VARIABLE.search(target)
    if match is None or depth > 8:
        return [target]
    name = match.group(1)
    values = [str(variables[name])] if name in variables else defined.get(name, [match.group(0)])
    if values == [match.group(0)]:
        return [target]
    return [path for value in values
            for path in _resolved(target[:match.start()] + value + target[match.end():],
                                  variables, defined, depth + 1)]


def _commands(text: str) -> str:
    """A deck's lines without comments (a '#' outside quotes) and without blank lines."""
    lines = (_without_comment(line).rstrip() for line in text.splitlines())
    return "\n".join(line for line in lines if line.strip())


def _without_comment(line: str) -> str:
    quote = None
    for i, char in enumerate(line):
        if quote:
            quote = None if char == quote else quote
        elif char in "'\"":
            quote = char
        elif char == "#":
            return line[:i]
    return line


@functools.lru_cache(maxsize=None)
def model_identity(root=REPO_ROOT) -> str:
    """16 hex digits of the SHA-256 over the files of MODEL_SOURCES (paths and contents)."""
    root, digest = Path(root), hashlib.sha256()
    for name, whole in MODEL_SOURCES:
        top = root / name
        files = sorted(p for p in top.rglob("*") if p.is_file()) if whole else [top]
        for path in files:
            if "__pycache__" not in path.parts:
                _add(digest, path.relative_to(root).as_posix(), path.read_bytes())
    return digest.hexdigest()[:IDENTITY_DIGITS]


def checkout_state(root=REPO_ROOT) -> dict:
    """{"commit": HEAD's sha or "unknown", "clean": bool} of the checkout at `root`; without
    git (a tarball) the commit is unknown and the tree not clean, as nothing vouches for it."""
    try:
        top = _git(root, "rev-parse", "--show-toplevel").strip()
        if Path(top).resolve() != Path(root).resolve():
            raise ValueError(top)
        commit = _git(root, "rev-parse", "HEAD").strip()
        clean = _git(root, "status", "--porcelain", "--", *CLEAN_PATHS).strip() == ""
    except (OSError, ValueError, subprocess.CalledProcessError):
        return {"commit": UNKNOWN_COMMIT, "clean": False}
    return {"commit": commit, "clean": clean}


def _git(root, *args) -> str:
    return subprocess.run(["git", "-C", str(root), *args], check=True, capture_output=True,
                          text=True).stdout


def same_version(a, b) -> bool:
    """Whether two code versions (dicts as code_version's, or None for none recorded) have the
    same run and measure identities. None is of no known version, so never the same."""
    return bool(a and b and all(a.get(k) and a.get(k) == b.get(k) for k in IDENTITY_COLUMNS))


def set_version(versions) -> dict:
    """The version of a replica set made by the runs of `versions` (in seed order): the last
    one's commit, clean if all are, their shared measure identity, and as run identity a hash
    over theirs; MIXED when one recorded none or their measure identities differ; None for no
    runs."""
    versions = list(versions)
    if not versions:
        return None
    if any(not (v and v.get("run_identity")) for v in versions) or \
            len({v.get("measure_identity") for v in versions}) != 1:
        return dict(MIXED)
    runs = hashlib.sha256(" ".join(v["run_identity"] for v in versions).encode())
    return {"commit": versions[-1]["commit"], "clean": all(v["clean"] for v in versions),
            "run_identity": runs.hexdigest()[:IDENTITY_DIGITS],
            "measure_identity": versions[0]["measure_identity"]}


def describe(version) -> str:
    """A version in words: 'run identity R, measure identity M (commit C, clean)', 'mixed
    versions' or 'no recorded version'."""
    if not version or not version.get("run_identity"):
        return "no recorded version"
    if version["run_identity"] == MIXED["run_identity"]:
        return "mixed versions"
    state = "clean" if version.get("clean") else "uncommitted changes"
    return (f"run identity {version['run_identity']}, measure identity "
            f"{version.get('measure_identity')} (commit {str(version.get('commit'))[:12]}, "
            f"{state})")


def version_columns(version) -> dict:
    """The CODE_COLUMNS of a results.csv row for `version` (empty for None)."""
    return {name: (version or {}).get(name) for name in CODE_COLUMNS}
