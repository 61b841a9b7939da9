"""Measuring what LIGGGHTS wrote: dumps as pandas (dump), the regime and angle of repose of a heap
(repose, repose_report, heap_plot), chain-aware statistics (chain_statistics, analysis_*),
ParaView files, figures and a finished run folder's results (run_folder). It may import model and
core; it runs nothing."""
