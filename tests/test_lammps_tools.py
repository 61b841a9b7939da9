"""The tools around the LAMMPS case: timing parser, tables, parameters, environment, errors."""
import math

import numpy as np
import pytest

from flexchain_tools import lammps_case, lammps_env
from flexchain_tools.errors import UserError
from flexchain_tools.model_settings import read_model_settings

MODEL = read_model_settings()

# The end of a real log: LAMMPS 22 Jul 2025 update 4, in.bench_lammps, 84 chains of 24 beads on
# 2 ranks, `run 200` then `run 2000` (shortened: the Nlocal/Histogram block of the first run).
LOG = """\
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


def test_parse_lammps_timing_takes_the_last_run():
    assert lammps_case.parse_lammps_timing(LOG) == {
        "loop_time": 0.613173, "nprocs": 2, "steps": 2000, "atoms": 2016,
        "breakdown": {"pair": 0.014869, "bond": 0.094732, "neigh": 0.0, "comm": 0.3947,
                      "output": 0.00029214, "modify": 0.075282, "other": 0.0333}}


def test_parse_lammps_timing_refuses_unfinished_logs():
    with pytest.raises(UserError, match="no 'Loop time of"):
        lammps_case.parse_lammps_timing(LOG[:LOG.index("Loop time")])
    cut = LOG[:LOG.rindex("Modify  |")]
    with pytest.raises(UserError, match="lacks the timing of modify, other"):
        lammps_case.parse_lammps_timing(cut)


def test_tables_have_their_kinks_on_nodes(tmp_path):
    variables = lammps_case.write_tables(MODEL, tmp_path)
    link = np.loadtxt(tmp_path / lammps_case.BOND_TABLE, skiprows=5)
    r = link[:, 1]
    assert variables["bond_n"] == len(r) and np.allclose(np.diff(r), np.diff(r)[0])
    for kink in (MODEL["d0"], MODEL["d0"] + MODEL["l0"]):
        assert np.abs(r - kink).min() < 1e-18
    # F = -dE/dr between nodes on every branch (E piecewise quadratic, F linear: the mean of F)
    np.testing.assert_allclose(-np.diff(link[:, 2]) / np.diff(r),
                               0.5 * (link[1:, 3] + link[:-1, 3]), rtol=1e-6, atol=1e-9)
    flex = np.loadtxt(tmp_path / lammps_case.ANGLE_TABLE, skiprows=5)
    theta = flex[:, 1]
    assert variables["angle_n"] == len(theta) and theta[0] == 0 and theta[-1] == 180
    stop = np.abs(theta - MODEL["theta0"]).argmin()
    assert abs(theta[stop] - MODEL["theta0"]) < 1e-12
    assert np.all(flex[stop:, 2:] == 0) and np.all(flex[:stop, 3] > 0)


def test_grids_for_other_parameters():
    model = dict(MODEL, l0=0.0)
    assert np.abs(lammps_case.link_grid(model) - MODEL["d0"]).min() < 1e-18
    assert np.abs(lammps_case.angle_grid(137.25) - 137.25).min() < 1e-12
    with pytest.raises(UserError, match="not a multiple of 1/1000 degree"):
        lammps_case.angle_grid(140.0001)


def test_parameters_of_the_seed():
    mass = lammps_case.bead_mass(MODEL)
    p = lammps_case.lammps_parameters(MODEL, mass)
    assert p["eta_n"] == pytest.approx(2 * 0.2 * math.sqrt(mass * 1e6))   # 2.29 N s/m
    assert p["xt"] == pytest.approx(1.0)
    assert (p["k_roll"], p["mu_roll"], p["k_roll_wall"], p["mu_roll_wall"]) == (4e6, 1.0, 1e6, 0.5)
    assert p["comm_cutoff"] == pytest.approx(3.5e-3)
    with pytest.raises(UserError, match="beta_t > 0 needs beta_n > 0"):
        lammps_case.lammps_parameters(dict(MODEL, beta_n=0.0), mass)


def test_open_mpi_variables_do_not_reach_mpich(tmp_path, monkeypatch):
    """Under Open MPI's mpirun a process inherits PMIX_* (and OMPI_*): MPICH would try to join
    that job and abort in MPI_Init. The LAMMPS commands drop them."""
    monkeypatch.setenv("PMIX_RANK", "0")
    monkeypatch.setenv("OMPI_COMM_WORLD_SIZE", "4")
    prefix = lammps_env.environment_prefix()
    assert "--unset=PMIX_RANK" in prefix and "--unset=OMPI_COMM_WORLD_SIZE" in prefix
    assert "OMP_NUM_THREADS=1" in prefix
    deck = tmp_path / "in.empty"
    deck.write_text("units si\nregion b block 0 1 0 1 0 1\ncreate_box 1 b\nmass 1 1.0\nrun 0\n")
    for nprocs in (1, 2):
        output = lammps_env.run_lammps(deck, tmp_path, nprocs=nprocs, timeout=60)
        assert f"on {nprocs} procs for 0 steps" in output


def test_a_failing_deck_raises_with_its_error_and_tail(tmp_path):
    deck = tmp_path / "in.bad"
    deck.write_text("units si\nno_such_command 1\n")
    with pytest.raises(lammps_env.LammpsError) as failure:
        lammps_env.run_lammps(deck, tmp_path, timeout=60)
    assert failure.value.message.startswith("ERROR: Unknown command")
    assert "last lines of the LAMMPS output" in str(failure.value)
    assert "no_such_command" in failure.value.output


def test_lammps_version():
    assert lammps_env.lammps_version().startswith("22 Jul 2025 - Update 4")
