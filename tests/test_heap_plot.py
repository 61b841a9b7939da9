"""The tools write their figures without choosing a matplotlib backend for their caller."""
import subprocess
import sys
import textwrap

from flexchain_tools.running.liggghts import REPO_ROOT

PROGRAM = textwrap.dedent("""
    import sys
    import matplotlib
    matplotlib.use("svg")            # the caller's choice, e.g. a notebook's inline backend
    sys.path[:0] = [{scripts!r}, {tests!r}]
    from flexchain_tools.measure.heap_plot import plot_heap
    from flexchain_tools.measure.repose import measure_heap
    # every module that draws (analysis_plot chose Agg when it was imported)
    import flexchain_tools.measure.analysis_plot
    import flexchain_tools.studies.calibrate
    import flexchain_tools.studies.sweep
    import flexchain_tools.studies.transition
    from flexchain_tools.measure.figures import new_figure, save_png
    figure, axes = new_figure()
    axes.plot([0, 1], [1, 0])
    save_png(figure, {png!r} + ".line.png")
    from repose_reference import cone
    frame = cone(30, 0.03, seed=1)
    plot_heap(frame, measure_heap(frame), {png!r}, title="a cone of 30 deg")
    print(matplotlib.get_backend())
""")


def test_the_picture_is_written_and_the_callers_backend_kept(tmp_path):
    png = tmp_path / "heap.png"
    program = PROGRAM.format(scripts=str(REPO_ROOT / "scripts"), tests=str(REPO_ROOT / "tests"),
                             png=str(png))
    result = subprocess.run([sys.executable, "-c", program], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "svg"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(tmp_path.glob(".heap.png.*"))      # no temporary left behind
