"""The package's layers: a module imports only its own layer and the layers below it
(flexchain_tools.LAYERS, lowest first; the modules at the package's top, cli and __main__, stand
above them all)."""
import ast
from pathlib import Path

import pytest

import flexchain_tools
from flexchain_tools import LAYERS

PACKAGE = Path(flexchain_tools.__file__).parent
TOP = len(LAYERS)


def layer_of(dotted: str) -> int:
    """The rank of a module below the package, by dotted name: its sub-package's place in
    LAYERS, TOP for a module at the package's top (cli)."""
    first = dotted.split(".")[0]
    return LAYERS.index(first) if first in LAYERS else TOP


def imported(path: Path) -> list:
    """The package modules `path` imports (at the top or in a function), dotted below the
    package."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            parts = node.module.split(".")
            if parts[0] == "flexchain_tools":
                below = parts[1:] or [a.name for a in node.names]
                found += [".".join(below)] if parts[1:] else below
        elif isinstance(node, ast.Import):
            found += [a.name.split(".", 1)[1] for a in node.names
                      if a.name.startswith("flexchain_tools.")]
    return found


MODULES = sorted(p for p in PACKAGE.rglob("*.py") if "__pycache__" not in p.parts)


def dotted_name(path: Path) -> str:
    return ".".join(path.relative_to(PACKAGE).with_suffix("").parts)


@pytest.mark.parametrize("path", MODULES, ids=dotted_name)
def test_a_module_imports_no_higher_layer(path):
    own = layer_of(dotted_name(path))
    higher = [name for name in imported(path)
              if name not in flexchain_tools.__all__ and layer_of(name) > own]
    assert not higher, f"{dotted_name(path)} imports a higher layer: {higher}"


def test_every_module_lives_in_a_layer():
    loose = [dotted_name(p) for p in MODULES if len(p.relative_to(PACKAGE).parts) == 1]
    assert sorted(loose) == ["__init__", "__main__", "cli"]
    assert sorted(p.name for p in PACKAGE.iterdir()
                  if p.is_dir() and p.name != "__pycache__") == sorted(LAYERS)


def test_each_layer_says_what_it_is_for_and_may_import():
    for layer in LAYERS:
        doc = ast.get_docstring(ast.parse((PACKAGE / layer / "__init__.py").read_text()))
        assert doc and "import" in doc, f"{layer}/__init__.py needs a docstring"


def test_the_check_sees_an_upward_import(tmp_path):
    module = tmp_path / "m.py"
    module.write_text("from flexchain_tools.studies.sweep import run_sweep\n"
                      "def f():\n    from flexchain_tools.running import heap\n")
    assert imported(module) == ["studies.sweep", "running"]
    assert layer_of("studies.sweep") > layer_of("measure.repose")
