"""Redraw the plots of every study in a folder from its raw results alone (no run folders):
results.csv -> the sweep's plots, transition.csv -> transition.png, calibration.json ->
calibration.png. Each study command draws the same plots when it finishes."""
import json
from pathlib import Path

import pandas as pd

from flexchain_tools.measure.run_folder import load_results
from flexchain_tools.studies.calibrate import plot_calibration
from flexchain_tools.studies.sweep import draw_sweep_plots
from flexchain_tools.studies.transition import (critical_aspect_ratios, plot_transition,
                                               transition_table)


def redraw(folder) -> list:
    """The plots of every study folder below `folder` (itself included), redrawn; their paths."""
    drawn = []
    for results in sorted(Path(folder).rglob("results.csv")):
        drawn += draw_sweep_plots(load_results(results), results.parent)
    for transition in sorted(Path(folder).rglob("transition.csv")):
        # the shapes from the study's results where it has them (a transition.csv written
        # before shapes were has none)
        results = transition.parent / "results.csv"
        table = (transition_table(load_results(results)) if results.is_file()
                 else pd.read_csv(transition))
        path = transition.parent / "transition.png"
        plot_transition(table, critical_aspect_ratios(table), path)
        drawn.append(path)
    for calibration in sorted(Path(folder).rglob("calibration.json")):
        path = calibration.parent / "calibration.png"
        plot_calibration(json.loads(calibration.read_text()), path)
        drawn.append(path)
    return drawn
