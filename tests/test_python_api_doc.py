"""docs/python-api.md: its Python examples run, in order, on a real run folder and sweep."""
import contextlib
import io
import re

from flexchain_tools.model.heap_case import make_case
from flexchain_tools.running.liggghts import REPO_ROOT
from flexchain_tools.studies.replicas import replica_dir
from flexchain_tools.studies.sweep import case_dir, run_sweep, write_results

DOC = REPO_ROOT / "docs" / "python-api.md"


def test_the_examples_of_the_python_api_doc_run(quick_run, tmp_path, monkeypatch):
    blocks = re.findall(r"^```python\n(.*?)^```", DOC.read_text(), re.MULTILINE | re.DOTALL)
    assert len(blocks) >= 5
    # The folders the examples name: the quick run, and a sweep whose one case is that run
    # (complete, so the sweep collects it without running anything).
    runs = tmp_path / "runs"
    runs.mkdir()
    (runs / quick_run.name).symlink_to(quick_run)
    case = make_case("lift", 12, 0.3, "quick")
    case_dir(runs / "sweep", case).mkdir(parents=True)
    replica_dir(case_dir(runs / "sweep", case), case.seed).symlink_to(quick_run)
    write_results(run_sweep([case], runs / "sweep", replicas=1, stream=io.StringIO()),
                  runs / "sweep")
    monkeypatch.chdir(tmp_path)
    namespace = {}
    output = io.StringIO()
    for block in blocks:
        with contextlib.redirect_stdout(output):
            exec(compile(block, str(DOC), "exec"), namespace)
    printed = output.getvalue()
    assert namespace["heap"].regime in printed             # measure_heap's example
    assert "taut" in printed
    assert namespace["analysis"].summary["step"].tolist() == namespace["folder"].steps()
    assert namespace["results"]["regime"].iloc[0] == namespace["summary"]["outputs"]["regime"]
