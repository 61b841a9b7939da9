"""Running one heap: the LIGGGHTS command line and its logs (liggghts, run_log), the run folder's
inputs (heap_prepare), the deck under mpirun (deck_runner) on its processor grids (processors),
the whole heap from case to summary (heap), the folder's lock, the code version a run records
(provenance), and the runners that put many heaps onto cores or SLURM (heap_runners,
slurm_array, layout). It may import measure, model and core."""
