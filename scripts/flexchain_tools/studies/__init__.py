"""Studies of many heaps: replica sets and their statistics (replicas), grids of cases (sweep), the
calibration of mu (calibrate), the column-to-pile transition (transition), size series, a study's
command record (study) and the redrawing of committed studies (validation_plots). It may import
every layer below the command line: benchmark, running, measure, model and core."""
