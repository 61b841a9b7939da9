"""Regenerate docs/images/repose_example.png: `flexchain repose` on a synthetic 32-degree cone.

    PYTHONPATH=scripts:tests .venv/bin/python docs/images/make_repose_example.py
"""
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from repose_reference import cone, dump_text

here = Path(__file__).resolve().parent
with tempfile.TemporaryDirectory() as folder:
    dump = Path(folder) / "dump.cone32"
    dump.write_text(dump_text({0: cone(32, 0.05, seed=4)}))
    subprocess.run([sys.executable, "-m", "flexchain_tools", "repose", str(dump)], check=True)
    shutil.copy(Path(folder) / "heap.png", here / "repose_example.png")
