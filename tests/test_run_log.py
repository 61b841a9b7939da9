"""run_log: one reader of LIGGGHTS and LAMMPS output (failures, loops, timing, thermo)."""
import sys

import pytest

from flexchain_tools.core.errors import UserError
from flexchain_tools.running.run_log import (SECTIONS, LammpsError, LiggghtsError, RunError,
                                             failure, last_run_timing, liggghts_thermo_name,
                                             run_checked, run_loops, thermo_tables)

# The end of a real LIGGGHTS 3.8.0 screen output (tests/decks/in.stock_settle, `-var steps 100`,
# after a first run of 50 steps added here): no Bond line (no molecules) and no Modfy line, which
# LIGGGHTS leaves out when they took no time.
LIGGGHTS = """\
LIGGGHTS (Version LIGGGHTS-PUBLIC 3.8.0, compiled 2026-12-16-02:31:56 by root, git commit unknown)
    Step    Atoms         KinEng           zmax          zmean 
       0      288  4.2784178e-06        0.01875           0.01 
      50      288  4.2875106e-06    0.018749951   0.0099999510 
Loop time of 0.0006 on 1 procs for 50 steps with 288 atoms, finish time Wed Dec 16 02:34:57 2026

    Step    Atoms         KinEng           zmax          zmean 
      50      288  4.2875106e-06    0.018749951   0.0099999510 
     100      288  4.2966449e-06    0.018749804   0.0099998038 
Loop time of 0.0011681 on 1 procs for 100 steps with 288 atoms, finish time Wed Dec 16 02:34:57 2026


Pair  time (%) = 0.000630664 (53.9907)
Neigh time (%) = 0 (0)
Comm  time (%) = 4.187e-06 (0.358446)
Outpt time (%) = 1.0763e-05 (0.921413)
Other time (%) = 0.000522483 (44.7294)

Nlocal:    288 ave 288 max 288 min
"""

# The end of a real log: LAMMPS 22 Jul 2025 update 4, in.bench_lammps, 84 chains of 24 beads on
# 2 ranks, `run 200` then `run 2000` (shortened: the Nlocal/Histogram block of the first run).
LAMMPS = """\
  200        2016   8.1663899e-08
Loop time of 0.0565266 on 2 procs for 200 steps with 2016 atoms

45.5% CPU use with 2 MPI tasks x 1 OpenMP threads

MPI task timing breakdown:
Section |  min time  |  avg time  |  max time  |%varavg| %total
---------------------------------------------------------------
Pair    | 0.0014025  | 0.001508   | 0.0016134  |   0.3 |  2.67
Bond    | 0.0091632  | 0.009227   | 0.0092908  |   0.1 | 16.32
Neigh   | 0          | 0          | 0          |   0.0 |  0.00
Comm    | 0.037238   | 0.037429   | 0.03762    |   0.1 | 66.21
Output  | 3.3999e-05 | 4.1058e-05 | 4.8117e-05 |   0.0 |  0.07
Modify  | 0.0071807  | 0.0073265  | 0.0074722  |   0.2 | 12.96
Other   |            | 0.0009952  |            |       |  1.76

Neighbor list builds = 0
Dangerous builds = 0
run             ${steps}
run             2000
Generated 0 of 0 mixed pair_coeff terms from geometric mixing rule
Per MPI rank memory allocation (min/avg/max) = 19.55 | 19.55 | 19.55 Mbytes
   Step        Atoms        KinEng
       200        2016   8.1663899e-08
      2200        2016   9.8813316e-06
Loop time of 0.613173 on 2 procs for 2000 steps with 2016 atoms

34.2% CPU use with 2 MPI tasks x 1 OpenMP threads

MPI task timing breakdown:
Section |  min time  |  avg time  |  max time  |%varavg| %total
---------------------------------------------------------------
Pair    | 0.01386    | 0.014869   | 0.015878   |   0.8 |  2.42
Bond    | 0.094141   | 0.094732   | 0.095324   |   0.2 | 15.45
Neigh   | 0          | 0          | 0          |   0.0 |  0.00
Comm    | 0.38284    | 0.3947     | 0.40656    |   1.9 | 64.37
Output  | 9.4168e-05 | 0.00029214 | 0.00049011 |   0.0 |  0.05
Modify  | 0.071154   | 0.075282   | 0.079411   |   1.5 | 12.28
Other   |            | 0.0333     |            |       |  5.43

Nlocal:           1008 ave        1018 max         998 min
Histogram: 1 0 0 0 0 0 0 0 0 1
Total wall time: 0:00:01
"""


def test_liggghts_timing_of_the_last_run_with_the_sections_it_left_out_at_zero():
    assert last_run_timing(LIGGGHTS, "LIGGGHTS") == {
        "loop_time": 0.0011681, "nprocs": 1, "steps": 100, "atoms": 288,
        "breakdown": {"pair": 0.000630664, "bond": 0.0, "neigh": 0.0, "comm": 4.187e-06,
                      "output": 1.0763e-05, "modify": 0.0, "other": 0.000522483}}


def test_lammps_timing_of_the_last_run_is_the_avg_column():
    assert last_run_timing(LAMMPS, "LAMMPS") == {
        "loop_time": 0.613173, "nprocs": 2, "steps": 2000, "atoms": 2016,
        "breakdown": {"pair": 0.014869, "bond": 0.094732, "neigh": 0.0, "comm": 0.3947,
                      "output": 0.00029214, "modify": 0.075282, "other": 0.0333}}


@pytest.mark.parametrize("log, program", [(LIGGGHTS, "LIGGGHTS"), (LAMMPS, "LAMMPS")])
def test_unfinished_or_cut_logs_are_refused(log, program):
    with pytest.raises(UserError, match=f"no 'Loop time of ...' line in the {program} output"):
        last_run_timing(log[:log.index("Loop time")], program)
    # cut inside the last breakdown: Other, the last section both codes print, is missing
    cut = log[:log.rindex("Other ")]
    with pytest.raises(UserError, match=f"breakdown of the last run in the {program} output is "
                                        "cut off"):
        last_run_timing(cut, program)
    # the breakdown of an earlier run does not stand in for the last one's
    with pytest.raises(UserError, match="cut off"):
        last_run_timing(cut + "Loop time of 1 on 1 procs for 5 steps with 9 atoms\n", program)


def test_loops_and_thermo_tables_of_both_codes():
    assert run_loops(LIGGGHTS) == [(0.0006, 1, 50, 288), (0.0011681, 1, 100, 288)]
    assert run_loops(LAMMPS) == [(0.0565266, 2, 200, 2016), (0.613173, 2, 2000, 2016)]
    assert run_loops(LIGGGHTS)[-1].steps == 100
    liggghts = thermo_tables(LIGGGHTS)
    assert [len(t) for t in liggghts] == [2, 2]
    assert list(liggghts[1].columns) == ["Step", "Atoms", "KinEng", "zmax", "zmean"]
    assert liggghts[1]["KinEng"].iloc[-1] == 4.2966449e-06
    lammps = thermo_tables(LAMMPS)
    assert lammps[-1]["KinEng"].tolist() == [8.1663899e-08, 9.8813316e-06]
    assert set(SECTIONS) == set(last_run_timing(LAMMPS, "LAMMPS")["breakdown"])


@pytest.mark.parametrize("output, code, expected", [
    ("Step\nERROR: Unknown command: foo (input.cpp:250)\nERROR: again\n", 0,
     "ERROR: Unknown command: foo (input.cpp:250)"),          # an ERROR line wins, exit code 0
    ("ERROR on proc 1: Bond atoms 3 4 missing (ntopo.cpp:92)\n", 1,
     "ERROR on proc 1: Bond atoms 3 4 missing (ntopo.cpp:92)"),
    ("Segmentation fault\n", 139, "LAMMPS exited with code 139"),
    ("Total wall time: 0:00:01\n", 0, None),
])
def test_failure_is_the_first_error_line_or_the_exit_code(output, code, expected):
    assert failure(output, code, "LAMMPS") == expected


def test_run_checked_raises_the_class_asked_for_with_the_reason_and_the_tail(tmp_path):
    lines = "".join(f"line {k}\\n" for k in range(40))
    program = f"import sys; sys.stdout.write('{lines}ERROR: broken (x.cpp:1)\\n'); sys.exit(0)"
    with pytest.raises(LiggghtsError) as failed:
        run_checked([sys.executable, "-c", program], tmp_path, LiggghtsError)
    error = failed.value
    assert isinstance(error, RunError) and not isinstance(error, LammpsError)
    assert error.message == "ERROR: broken (x.cpp:1)"
    assert "--- last lines of the LIGGGHTS output ---" in str(error)
    assert "line 39" in str(error) and "line 10" not in str(error)    # the last 25 lines
    assert error.output.startswith("line 0\n")

    with pytest.raises(LammpsError, match="LAMMPS did not finish within 0.5 s"):
        run_checked([sys.executable, "-c", "import time; time.sleep(30)"], tmp_path,
                    LammpsError, timeout=0.5)
    assert run_checked([sys.executable, "-c", "print('ok')"], tmp_path, LammpsError) == "ok\n"
    with pytest.raises(LammpsError, match="LAMMPS exited with code 3"):
        run_checked([sys.executable, "-c", "raise SystemExit(3)"], tmp_path, LammpsError)


def test_liggghts_names_a_thermo_column_by_the_first_8_characters_of_its_id():
    assert liggghts_thermo_name("c_zmax") == "zmax"
    assert liggghts_thermo_name("v_ke_per_bead") == "ke_per_b"
    assert liggghts_thermo_name("f_wall") == "wall"
    with pytest.raises(ValueError, match="not a compute, fix or variable keyword: step"):
        liggghts_thermo_name("step")
