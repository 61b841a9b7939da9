"""The tools around the LAMMPS cases: tables, Lepton expressions, parameters, environment, errors
(their output is read by run_log: tests/test_run_log.py)."""
import numpy as np
import pytest

from flexchain_tools.benchmark import lammps_case, lammps_env, lammps_lepton
from flexchain_tools.core.errors import UserError
from flexchain_tools.model.model_settings import read_model_settings
from flexchain_tools.running.liggghts import REPO_ROOT

MODEL = read_model_settings()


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


def test_parameters_of_the_model():
    # by hand: a steel bead of 2 mm is 7850 kg/m^3 * 4.18879e-9 m^3 = 3.28820e-5 kg; the dashpot
    # of damping ratio 0.2 at k_n = 1e6 N/m is 0.2 * 2 * sqrt(3.28820e-5 kg * 1e6 N/m) = 2.29371
    # N s/m, and the tangential one (beta_t = beta_n, k_t = k_n) is as large: x_gamma_t = 1
    mass = lammps_case.bead_mass(MODEL)
    assert mass == pytest.approx(3.28820e-5, rel=1e-5)
    p = lammps_case.lammps_parameters(MODEL, mass)
    assert p["eta_n"] == pytest.approx(2.29371, rel=1e-5)
    assert p["xt"] == pytest.approx(1.0)
    assert p["bead_mass"] == mass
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


def test_building_a_command_installs_nothing(tmp_path, monkeypatch):
    """Only running LAMMPS sets up .venv-lammps; a command for a missing environment is a clear
    error, and one for a present environment needs no install check."""
    def no_install():
        raise AssertionError("lammps_command must not set up .venv-lammps")

    monkeypatch.setattr(lammps_env, "ensure_lammps_env", no_install)
    monkeypatch.setattr(lammps_env, "VENV", tmp_path / "missing")
    with pytest.raises(UserError, match=".venv-lammps is not set up"):
        lammps_env.lammps_command("in.deck", nprocs=2)
    (tmp_path / "venv" / "bin").mkdir(parents=True)
    for tool in ("lmp", "mpirun"):
        (tmp_path / "venv" / "bin" / tool).write_text("")
    monkeypatch.setattr(lammps_env, "VENV", tmp_path / "venv")
    command = lammps_env.lammps_command("in.deck", nprocs=2, variables={"steps": 10})
    assert command[-4:] == ["-nocite", "-var", "steps", "10"]
    assert str(tmp_path / "venv" / "bin" / "mpirun") in command


def test_lepton_links_need_a_free_range_and_a_known_style(tmp_path):
    with pytest.raises(UserError, match="needs l0 > 0, got l0 = 0.0"):
        lammps_lepton.tether_expression(dict(MODEL, l0=0.0))
    with pytest.raises(UserError, match=r"needs theta0 in \(0, 180\) degrees, got 180.0"):
        lammps_lepton.flex_lock_expression(dict(MODEL, theta0=180.0), 0.0125)
    with pytest.raises(UserError, match="the LAMMPS links are one of table, lepton, got 'spline'"):
        lammps_case.model_variables(MODEL, tmp_path, links="spline")


def test_lepton_commands_are_the_documented_ones():
    """LAMMPS reads each expression as one word (no whitespace), and docs/lammps-mapping.md
    shows the commands that the case runs with the model's values."""
    tether = lammps_lepton.tether_expression(MODEL)
    lock = lammps_lepton.flex_lock_expression(MODEL, lammps_case.flex_stiffness(MODEL))
    assert not any(character.isspace() for character in tether + lock)
    doc = (REPO_ROOT / "docs" / "lammps-mapping.md").read_text()
    assert f"bond_coeff 1 {MODEL['d0']!r} {tether}\n" in doc
    assert f"angle_coeff 1 {MODEL['theta0']!r} {lock}\n" in doc
