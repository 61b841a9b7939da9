"""docs/python-api.md: its Python examples run, in order, on a real run folder and sweep."""
import contextlib
import io
import re

from flexchain_tools.heap import PRESETS, HeapCase
from flexchain_tools.liggghts import REPO_ROOT
from flexchain_tools.sweep import case_dir, run_sweep, write_results

DOC = REPO_ROOT / "docs" / "python-api.md"


def test_the_examples_of_the_python_api_doc_run(quick_run, tmp_path, monkeypatch):
    blocks = re.findall(r"^```python\n(.*?)^```", DOC.read_text(), re.MULTILINE | re.DOTALL)
    assert len(blocks) >= 5
    # The folders the examples name: the quick run, and a sweep whose one case is that run
    # (complete, so the sweep collects it without running anything).
    runs = tmp_path / "runs"
    runs.mkdir()
    (runs / quick_run.name).symlink_to(quick_run)
    case = HeapCase("lift", 12, 0.3, PRESETS["quick"])
    case_dir(runs / "sweep", case).parent.mkdir()
    case_dir(runs / "sweep", case).symlink_to(quick_run)
    write_results(run_sweep([case], runs / "sweep", stream=io.StringIO()), runs / "sweep")
    monkeypatch.chdir(tmp_path)
    namespace = {}
    output = io.StringIO()
    for block in blocks:
        with contextlib.redirect_stdout(output):
            exec(compile(block, str(DOC), "exec"), namespace)
    printed = output.getvalue()
    assert "heap" in printed and "taut" in printed
    assert namespace["analysis"].summary["step"].tolist() == namespace["folder"].steps()
    assert namespace["results"]["angle_of_repose_deg"].iloc[0] == \
        namespace["summary"]["outputs"]["angle_of_repose_deg"]
