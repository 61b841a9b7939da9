"""Figures for files: matplotlib Figures of their own, written atomically as PNG.

A Figure made here is not one of pyplot's: drawing and writing it needs no GUI and chooses no
backend, so the tools leave the backend of a user's notebook or script alone.
"""
from matplotlib.figure import Figure

from flexchain_tools.core.atomic import atomic_path


def new_figure(nrows=1, ncols=1, figsize=(5.5, 4), **subplots):
    """A Figure and its axes, as pyplot.subplots returns them (Figure.subplots options pass
    through, e.g. sharex)."""
    figure = Figure(figsize=figsize)
    return figure, figure.subplots(nrows, ncols, **subplots)


def save_png(figure, path, dpi=120):
    """Write `figure` to `path` as PNG: the file is complete or absent."""
    with atomic_path(path) as temporary:
        figure.savefig(temporary, format="png", dpi=dpi)
