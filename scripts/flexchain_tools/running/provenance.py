"""The version of the code that makes a heap: its commit, whether the tree is clean, and a
fingerprint of the files that make a heap.

The fingerprint decides "same code": the SHA-256 (its first 16 hex digits) over the paths and
contents of
- the decks and their include files: the files of inputs/ (not inputs/bench/, inputs/slurm/),
- the styles and the fixes compiled into LIGGGHTS: src_plugin/ and patches/,
- the modules of scripts/flexchain_tools/ that a heap run and its replica statistics import
  (heap.py, replicas.py and what they import, found in their source),
as they are in the working tree. In a git checkout the files are those git tracks or would add
(ignored files, such as a log.liggghts written in inputs/, do not count); without git (a
tarball) every file there, except Python's caches. A commit that changes only the docs, the
tests or the other commands keeps the fingerprint.

`clean` says that git sees no uncommitted change (modified or untracked) under inputs/,
src_plugin/, patches/ and scripts/; without git it is false, as nothing vouches for the tree,
and the commit is "unknown".
"""
import ast
import hashlib
import subprocess
from pathlib import Path

from flexchain_tools.core.checkout import REPO_ROOT

PACKAGE = "flexchain_tools"
# The modules whose import closure is the Python code that makes a heap and its statistics.
HEAP_MODULES = ("running.heap", "studies.replicas")
# The folders whose files make a heap, beside the package's modules: (folder, with sub-folders).
HEAP_FOLDERS = (("inputs", False), ("src_plugin", True), ("patches", True))
# Where an uncommitted change makes a tree unclean.
CLEAN_PATHS = ("inputs", "src_plugin", "patches", "scripts")
FINGERPRINT_DIGITS = 16
# The columns of a results.csv row that name the code version of the row.
CODE_COLUMNS = ("commit", "clean", "fingerprint")
UNKNOWN_COMMIT = "unknown"
# The version of a record made by several versions (a replica set, a run resumed by another).
MIXED = {"commit": "mixed", "clean": False, "fingerprint": "mixed"}


def code_version(root=REPO_ROOT) -> dict:
    """{"commit": HEAD's sha or "unknown", "clean": bool, "fingerprint": 16 hex digits} of the
    checkout at `root`, see the module's doc."""
    root = Path(root)
    tracked = _git_files(root)
    files = sorted(set(_folder_files(root, tracked)) | set(_module_files(root)))
    digest = hashlib.sha256()
    for path in files:
        digest.update(path.relative_to(root).as_posix().encode() + b"\0")
        digest.update(hashlib.sha256(path.read_bytes()).digest())
    if tracked is None:
        commit, clean = UNKNOWN_COMMIT, False
    else:
        commit = _git(root, "rev-parse", "HEAD").strip()
        clean = _git(root, "status", "--porcelain", "--", *CLEAN_PATHS).strip() == ""
    return {"commit": commit, "clean": clean,
            "fingerprint": digest.hexdigest()[:FINGERPRINT_DIGITS]}


def _git(root: Path, *args) -> str:
    return subprocess.run(["git", "-C", str(root), *args], check=True, capture_output=True,
                          text=True).stdout


def _git_files(root: Path):
    """The files git tracks or would add under root, as absolute paths; None if root is not
    the top of a git work tree (or there is no git)."""
    try:
        top = _git(root, "rev-parse", "--show-toplevel").strip()
        if Path(top).resolve() != root.resolve():
            return None
        listed = _git(root, "ls-files", "-z", "--cached", "--others", "--exclude-standard")
    except (OSError, subprocess.CalledProcessError):
        return None
    return {root / name for name in listed.split("\0") if name}


def _folder_files(root: Path, tracked):
    for folder, deep in HEAP_FOLDERS:
        base = root / folder
        candidates = base.rglob("*") if deep else base.glob("*")
        for path in candidates:
            if not path.is_file():
                continue
            if tracked is None:
                if "__pycache__" in path.parts or path.suffix == ".pyc":
                    continue
            elif path not in tracked:
                continue
            yield path


def _module_files(root: Path):
    """The .py files of the package's HEAP_MODULES and every package module they import (at
    the top or inside a function), by dotted name below the package (running.heap)."""
    package = root / "scripts" / PACKAGE
    seen, pending = set(), list(HEAP_MODULES)
    while pending:
        name = pending.pop()
        path = package / f"{name.replace('.', '/')}.py"
        if name in seen or not path.is_file():
            continue
        seen.add(name)
        pending += _imported_modules(path)
    return [package / f"{name.replace('.', '/')}.py" for name in seen]


def _imported_modules(path: Path) -> list:
    """The package modules that `path` imports, as dotted names below the package; for
    `from flexchain_tools.model import presets` both the sub-package and the module (only the
    one that is a file counts)."""
    names = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            parts = node.module.split(".")
            if parts[0] == PACKAGE and len(parts) > 1:
                below = ".".join(parts[1:])
                names += [below] + [f"{below}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            names += [a.name.split(".", 1)[1] for a in node.names
                      if a.name.startswith(PACKAGE + ".")]
    return names


def same_version(a, b) -> bool:
    """Whether two code versions (dicts of code_version, or None for none recorded) have the
    same fingerprint. None is of no known version, so never the same."""
    return bool(a and b and a.get("fingerprint") and a.get("fingerprint") == b.get("fingerprint"))


def combined(versions) -> dict:
    """The version of a record made by `versions` (in order): the last one's commit, clean if
    all are, when they share one fingerprint; MIXED when they do not (or one is not recorded);
    None when none is recorded."""
    versions = list(versions)
    if not versions or all(v is None for v in versions):
        return None
    if all(same_version(versions[0], v) for v in versions):
        return {**versions[-1], "clean": all(v["clean"] for v in versions)}
    return dict(MIXED)


def describe(version) -> str:
    """A version in words: 'fingerprint F (commit C, clean)', or 'no recorded version'."""
    if not version or not version.get("fingerprint"):
        return "no recorded version"
    if version["fingerprint"] == MIXED["fingerprint"]:
        return "mixed versions"
    state = "clean" if version.get("clean") else "uncommitted changes"
    return f"fingerprint {version['fingerprint']} (commit {str(version['commit'])[:12]}, {state})"


def version_columns(version) -> dict:
    """The CODE_COLUMNS of a results.csv row for `version` (empty for None)."""
    return {name: (version or {}).get(name) for name in CODE_COLUMNS}
