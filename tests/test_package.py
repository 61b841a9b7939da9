"""The package: `pip install .` into a venv that has the pinned requirements, the public API and
the `flexchain` console script away from the checkout, and what needs the checkout."""
import json
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

from flexchain_tools.running.liggghts import REPO_ROOT


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """A fresh venv that sees .venv's pinned requirements (through a .pth file) and into which
    `pip install .` put a copy of the checkout's package files, as a user's venv would get it."""
    root = tmp_path_factory.mktemp("package")
    source = root / "source"
    shutil.copytree(REPO_ROOT / "scripts" / "flexchain_tools",
                    source / "scripts" / "flexchain_tools",
                    ignore=shutil.ignore_patterns("__pycache__"))
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(REPO_ROOT / name, source)
    venv = root / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    site = Path(subprocess.run([venv / "bin" / "python", "-c",
                                "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                               capture_output=True, text=True, check=True).stdout.strip())
    (site / "pinned_requirements.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    result = subprocess.run([venv / "bin" / "python", "-m", "pip", "install", "--no-index",
                             "--no-build-isolation", str(source)],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    return venv, site, root


def away(venv, *args, cwd, **env):
    """Run the venv's program args[0] in cwd, without PYTHONPATH or FLEXCHAIN_ROOT unless given."""
    clean = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "FLEXCHAIN_ROOT")}
    return subprocess.run([str(venv / "bin" / args[0]), *map(str, args[1:])], cwd=cwd,
                          capture_output=True, text=True, timeout=300, env={**clean, **env})


def test_the_wheel_holds_the_package_and_its_console_script(installed):
    venv, site, _ = installed
    package = site / "flexchain_tools"
    assert (package / "__init__.py").is_file() and (package / "commands" / "analyse.py").is_file()
    assert not (site / "inputs").exists() and not (site / "tests").exists()
    script = (venv / "bin" / "flexchain").read_text()
    assert "from flexchain_tools.cli import main" in script


API = """
import json, sys
from pathlib import Path
import flexchain_tools
from flexchain_tools import (read_snapshot, read_snapshots, read_links, measure_heap, load_summary,
                             load_results, RunFolder, analyse)
run = Path(sys.argv[1])
print(json.dumps({
    "module": flexchain_tools.__file__,
    "beads": len(read_snapshot(run / "final.dump").atoms),
    "snapshots": len(read_snapshots(run / "final.dump")),
    "links_have_ids": read_links(run / "final.links.dump").has_ids,
    "angle": measure_heap(read_snapshot(run / "final.dump").atoms, base_z=0.0).angle_deg,
    "summary_angle": load_summary(run)["outputs"]["angle_of_repose_deg"],
    "dumps": len(RunFolder.open(run).steps()),
    "z_mean": float(analyse(run / "final.dump").summary["z_mean"].iloc[0]),
}))
"""


def test_the_public_api_works_away_from_the_checkout(installed, quick_run, tmp_path):
    venv, site, _ = installed
    result = away(venv, "python", "-c", API, quick_run, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    found = json.loads(result.stdout)
    assert Path(found["module"]).is_relative_to(site)
    assert found["beads"] == 720 and found["snapshots"] == 1 and found["links_have_ids"]
    assert found["angle"] == pytest.approx(found["summary_angle"])
    assert found["dumps"] == len(list((quick_run / "dump").glob("heap.*.dump")))
    assert 1.8 < found["z_mean"] < 8


def test_the_console_script_analyses_without_the_checkout(installed, quick_run, tmp_path):
    venv, _, _ = installed
    result = away(venv, "flexchain", "--help", cwd=tmp_path)
    assert result.returncode == 0 and "analyse" in result.stdout and "vtp" in result.stdout
    result = away(venv, "flexchain", "analyse", quick_run, "--out", tmp_path / "a", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "a" / "analysis.csv").is_file()


def test_a_run_folder_moved_away_from_any_checkout(installed, quick_run, tmp_path):
    venv, _, _ = installed
    copy = tmp_path / "moved"
    shutil.copytree(quick_run, copy)
    case = json.loads((copy / "case.json").read_text())
    case["prepared"]["variables"]["settings"] = "/nonexistent/inputs/model.settings"
    (copy / "case.json").write_text(json.dumps(case))
    result = away(venv, "flexchain", "analyse", copy, "--out", tmp_path / "a", cwd=tmp_path)
    assert result.returncode == 2
    assert "/nonexistent/inputs/model.settings" in result.stderr
    assert "FLEXCHAIN_ROOT" in result.stderr and len(result.stderr.strip().splitlines()) == 1
    result = away(venv, "flexchain", "analyse", copy, "--out", tmp_path / "a", cwd=tmp_path,
                  FLEXCHAIN_ROOT=str(REPO_ROOT))
    assert result.returncode == 0, result.stderr


def test_commands_that_run_liggghts_need_the_checkout(installed, tmp_path):
    venv, _, _ = installed
    result = away(venv, "flexchain", "heap", "--preset", "quick", "--out", tmp_path / "h",
                  cwd=tmp_path)
    assert result.returncode == 2
    assert "`heap` runs LIGGGHTS and needs a flexchain checkout" in result.stderr
    assert "set FLEXCHAIN_ROOT" in result.stderr and not (tmp_path / "h").exists()
    result = away(venv, "flexchain", "heap", "--preset", "quick", "--out", tmp_path / "h",
                  "--prepare-only", cwd=tmp_path, FLEXCHAIN_ROOT=str(REPO_ROOT))
    assert result.returncode == 0, result.stderr
    assert f"-var inputs {REPO_ROOT / 'inputs'}" in (tmp_path / "h" / "deck.vars").read_text()
    result = away(venv, "flexchain", "heap", "--out", tmp_path / "h2", cwd=tmp_path,
                  FLEXCHAIN_ROOT=str(tmp_path))
    assert result.returncode == 2 and f"FLEXCHAIN_ROOT={tmp_path} has no" in result.stderr


def test_the_bootstrap_installs_the_checkout_editable():
    """scripts/flexchain's .venv imports the checkout's own files, from any folder."""
    python = REPO_ROOT / ".venv" / "bin" / "python"
    clean = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    result = subprocess.run([python, "-c",
                             "import flexchain_tools; print(flexchain_tools.__file__)"],
                            cwd="/", capture_output=True, text=True, env=clean)
    assert result.returncode == 0, result.stderr
    assert Path(result.stdout.strip()) == REPO_ROOT / "scripts" / "flexchain_tools" / "__init__.py"
    assert (REPO_ROOT / ".venv" / "bin" / "flexchain").is_file()
