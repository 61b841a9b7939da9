"""flexchain_tools: prepare, run and analyse LIGGGHTS simulations of flexible granular chains.

The public API (docs/python-api.md), importable as `from flexchain_tools import ...`:
  read_snapshot, read_snapshots    a text dump's snapshot (or all of them) as pandas
  read_links                       a links dump: per link its two beads' ids, distance, force
  link_table                       the links of a step attributed to its beads: gap, tension, state
  measure_heap                     the angle of repose (and height, base radius) of a snapshot
  snapshot_statistics, analyse     chain-aware statistics of a snapshot, or of a whole run folder
  RunFolder, load_summary          a heap run folder; its summary.json
  load_results                     a sweep's results.csv
The names are loaded on first use, so that `python -m flexchain_tools.benchmark.peak_memory`
stays small.

The modules live in sub-packages, one per layer, each importing only the layers below it
(LAYERS, lowest first; tests/test_layers.py checks it): core, model, measure, running,
benchmark, studies, then commands, with cli (the command line) on top. docs/architecture.md
shows the layers and the flow of one heap through them.
"""
import importlib

LAYERS = ("core", "model", "measure", "running", "benchmark", "studies", "commands")

_API = {
    "read_snapshot": "measure.dump", "read_snapshots": "measure.dump", "read_links": "measure.dump",
    "link_table": "measure.chain_statistics", "snapshot_statistics": "measure.chain_statistics",
    "measure_heap": "measure.repose", "analyse": "measure.analysis_report",
    "RunFolder": "measure.run_folder", "load_summary": "measure.run_folder", "load_results": "measure.run_folder",
}
__all__ = sorted(_API)


def __getattr__(name):
    if name not in _API:
        raise AttributeError(f"module 'flexchain_tools' has no attribute {name!r}")
    return getattr(importlib.import_module(f"flexchain_tools.{_API[name]}"), name)


def __dir__():
    return sorted(set(globals()) | set(__all__))
