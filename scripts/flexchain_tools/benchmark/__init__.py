"""`flexchain bench`: the settled packing it starts from (bench_packing), the timed cases of
LIGGGHTS and LAMMPS (bench, lammps_case, lammps_lepton, lammps_env) and the peak memory of a
command. It may import running, measure, model and core."""
