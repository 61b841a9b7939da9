"""Configure-time behaviour of the superbuild: bad source trees, bad tarballs, missing packages,
and re-configures that copy nothing."""
import os
import subprocess
from pathlib import Path

import pytest

from flexchain_tools.benchmark import bench_packing
from flexchain_tools.running.liggghts import REPO_ROOT

PRISTINE_SRC = REPO_ROOT / "build" / "_deps" / "liggghts-pristine" / "LIGGGHTS-PUBLIC-3.8.0" / "src"


def configure(build_dir, *options, env=None):
    """Run the configure step; CMake wraps long messages, so stderr comes back on one line."""
    result = subprocess.run(["cmake", "-S", str(REPO_ROOT), "-B", str(build_dir), *options],
                            capture_output=True, text=True, timeout=300, env=env)
    result.stderr = " ".join(result.stderr.split())
    return result


def fake_liggghts_tree(root, version):
    root.mkdir(parents=True)
    for name in ("lammps.cpp", "Make.sh", "pair_gran.cpp"):
        (root / name).write_text("")
    (root / "version_liggghts.txt").write_text(version + "\n")
    return root


def test_missing_source_dir_names_what_is_expected(tmp_path):
    result = configure(tmp_path / "build", f"-DLIGGGHTS_SOURCE_DIR={tmp_path / 'nowhere'}")
    assert result.returncode != 0
    assert "is not a LIGGGHTS src/ tree: 'lammps.cpp' is missing" in result.stderr
    assert "LIGGGHTS-PUBLIC 3.8.x" in result.stderr


def test_tree_of_another_version_is_refused(tmp_path):
    tree = fake_liggghts_tree(tmp_path / "LIGGGHTS-PUBLIC-3.7.0" / "src", "3.7.0")
    result = configure(tmp_path / "build", f"-DLIGGGHTS_SOURCE_DIR={tree}")
    assert result.returncode != 0
    assert "holds LIGGGHTS version '3.7.0', but flexchain needs 3.8.x" in result.stderr


def test_checksum_mismatch_stops_and_removes_the_file(tmp_path):
    cache = tmp_path / "cache"
    cache.mkdir()
    tarball = cache / "liggghts_3.8.0+repack1.orig.tar.xz"
    tarball.write_bytes(b"not the LIGGGHTS tarball")
    result = configure(tmp_path / "build", f"-DFLEXCHAIN_CACHE_DIR={cache}")
    assert result.returncode != 0
    assert "Checksum mismatch" in result.stderr
    assert "c18721d9a870c5170f03b91e4f1ffe13335c66ed1f0ff2c64ebd3be91c37867a" in result.stderr
    assert not tarball.exists()


@pytest.mark.parametrize("variables, folder", [
    ({"FLEXCHAIN_CACHE_DIR": "{tmp}/mine", "XDG_CACHE_HOME": "{tmp}/xdg"}, "mine"),
    ({"FLEXCHAIN_CACHE_DIR": "", "XDG_CACHE_HOME": "{tmp}/xdg"}, "xdg/flexchain"),
    ({"FLEXCHAIN_CACHE_DIR": "", "XDG_CACHE_HOME": "", "HOME": "{tmp}/home"},
     "home/.cache/flexchain"),
])
def test_the_build_and_the_bench_share_one_cache_rule(tmp_path, monkeypatch, variables, folder):
    """The tarball cache (CMake) and the bench packings (bench_packing) use the same folder: a
    bad tarball placed there is found and refused by the configure step."""
    for name, value in variables.items():
        monkeypatch.setenv(name, value.format(tmp=tmp_path))
    cache = tmp_path / folder
    assert bench_packing.cache_root() == cache
    cache.mkdir(parents=True)
    tarball = cache / "liggghts_3.8.0+repack1.orig.tar.xz"
    tarball.write_bytes(b"not the LIGGGHTS tarball")
    result = configure(tmp_path / "build", env=dict(os.environ))
    assert result.returncode != 0 and "Checksum mismatch" in result.stderr, result.stderr
    assert not tarball.exists()


def test_user_tree_is_merged_and_a_reconfigure_touches_nothing(tmp_path):
    if not PRISTINE_SRC.is_dir():
        pytest.fail(f"{PRISTINE_SRC} is missing: the default build unpacks it")
    build = tmp_path / "build"
    first = configure(build, f"-DLIGGGHTS_SOURCE_DIR={PRISTINE_SRC}")
    assert first.returncode == 0, first.stderr
    merged = build / "liggghts-src" / "src"
    assert "use a named stream" in (merged / "utils.h").read_text()       # patch 0001 applied
    assert "int_to_string" in (PRISTINE_SRC / "utils.h").read_text()
    assert "use a named stream" not in (PRISTINE_SRC / "utils.h").read_text()  # source untouched
    plugin_files = sorted(p.name for p in (REPO_ROOT / "src_plugin").glob("*") if p.is_file())
    for name in plugin_files:
        assert (merged / name).read_bytes() == (REPO_ROOT / "src_plugin" / name).read_bytes()

    def stamps():
        return {p.name: p.stat().st_mtime_ns for p in merged.iterdir() if p.is_file()}

    before = stamps()
    second = configure(build)
    assert second.returncode == 0, second.stderr
    after = stamps()
    # Make.sh rewrites two files on every run: version_liggghts.h (with the build date; only
    # universe.cpp includes it) and style_contact_model.whitelist (read by Make.sh, never compiled).
    # Every other file, the generated style headers included, must keep its timestamp.
    changed = {name for name in before if after.get(name) != before[name]}
    assert changed <= {"version_liggghts.h", "style_contact_model.whitelist"}
    assert len(before) > 700 and before.keys() == after.keys()


def test_missing_packages_without_root_print_the_install_line(tmp_path):
    # Pretend that nothing is installed and that we are not root.
    fake_bin = tmp_path / "bin"
    fake_bin.mkdir()
    (fake_bin / "dpkg-query").write_text("#!/bin/sh\nexit 1\n")
    (fake_bin / "id").write_text("#!/bin/sh\necho 1000\n")
    for tool in fake_bin.iterdir():
        tool.chmod(0o755)
    env = dict(os.environ, PATH=f"{fake_bin}:{os.environ['PATH']}")
    result = subprocess.run(["bash", str(REPO_ROOT / "scripts" / "flexchain"), "test"],
                            capture_output=True, text=True, env=env, timeout=60)
    assert result.returncode == 1
    assert "missing Debian packages:" in result.stderr
    assert "apt-get update && apt-get install -y --no-install-recommends build-essential cmake" \
        in result.stderr
    assert "libvtk9-dev" in result.stderr
