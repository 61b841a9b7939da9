"""The finite-size fit theta(N) = theta_inf - a N^(-1/3) and the series' stopping rule, on
synthetic series with a known answer."""
import numpy as np
import pytest

from flexchain_tools.core.errors import UserError
from flexchain_tools.studies.size_series import fit_saturation, has_saturated

SIZES = np.array([2400, 4800, 9600, 19200, 38400])


def series(theta_inf, a):
    return theta_inf - a * SIZES ** (-1 / 3)


def test_an_exact_series_gives_its_parameters():
    fit = fit_saturation(SIZES, series(41.0, 120.0), np.full(5, 0.5))
    assert fit.theta_inf_deg == pytest.approx(41.0, abs=1e-9)
    assert fit.a_deg == pytest.approx(120.0, abs=1e-7)
    assert fit.chi2_per_dof == pytest.approx(0.0, abs=1e-12)
    # the error of the intercept from the weights alone: a positive number of the right size
    assert 0.5 < fit.theta_inf_sem_deg < 3.0


def test_noisy_series_recover_theta_inf_within_their_stated_error():
    rng = np.random.default_rng(3)
    sem = np.array([1.0, 0.8, 0.8, 0.6, 0.6])
    pulls = []
    for _ in range(400):
        angles = series(38.0, 90.0) + rng.normal(0.0, sem)
        fit = fit_saturation(SIZES, angles, sem)
        pulls.append((fit.theta_inf_deg - 38.0) / fit.theta_inf_sem_deg)
    pulls = np.array(pulls)
    # unbiased, and the stated error is the real one (scaled up when chi^2 > 1, so a little
    # larger on average: the pulls' spread lies a little below 1)
    assert abs(pulls.mean()) < 0.15
    assert 0.75 < pulls.std() < 1.1


def test_bad_series_are_clear_errors():
    with pytest.raises(UserError, match="at least 3 sizes"):
        fit_saturation([2400, 4800], [30.0, 31.0], [1.0, 1.0])
    with pytest.raises(UserError, match="positive"):
        fit_saturation(SIZES, series(40, 10), [1.0, 1.0, 0.0, 1.0, 1.0])


@pytest.mark.parametrize("a, b, sem, stops", [
    (40.0, 40.9, 0.5, True),     # 0.9 deg, 1.3 standard errors of the difference
    (40.0, 41.1, 0.2, False),    # more than 1 deg
    (40.0, 40.6, 0.2, False),    # below 1 deg but 2.1 standard errors
    (40.0, 40.55, 0.2, True),    # 1.94 standard errors
])
def test_a_series_stops_when_its_two_largest_sizes_agree(a, b, sem, stops):
    assert has_saturated(a, sem, b, sem) is stops
