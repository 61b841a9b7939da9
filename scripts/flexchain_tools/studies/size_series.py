"""The angle of repose against the heap's size: the finite-size fit and the stopping rule.

A heap's radius grows as N^(1/3), and the edge and cap effects on its flank as the share of
the flank they take, 1 / radius. So a size series is fitted as

    theta(N) = theta_inf - a N^(-1/3),

a straight line in x = N^(-1/3), by least squares weighted with the points' standard errors.
theta_inf (x = 0) is the converged angle, with the uncertainty of the fit's intercept.
"""
import math
from dataclasses import dataclass

import numpy as np

from flexchain_tools.core.errors import UserError

# A series may stop when its two largest sizes differ by less than this many degrees and by
# less than STOP_SEM_FACTOR standard errors of their difference.
STOP_DEG = 1.0
STOP_SEM_FACTOR = 2.0


@dataclass(frozen=True)
class SaturationFit:
    theta_inf_deg: float        # the angle of an infinite heap
    theta_inf_sem_deg: float    # its standard error
    a_deg: float                # theta_inf - theta(N) = a N^(-1/3)
    a_sem_deg: float
    chi2_per_dof: float         # of the weighted fit; about 1 when the form fits the points
    n_points: int


def fit_saturation(beads, angles_deg, sems_deg) -> SaturationFit:
    """Fit theta(N) = theta_inf - a N^(-1/3) to the series (N, angle, standard error of the
    angle), weighted by 1 / sem^2. With the chi^2 per degree of freedom above 1, the
    uncertainties are scaled up by its square root (the points scatter more than their errors
    say)."""
    n = np.asarray(beads, float)
    theta = np.asarray(angles_deg, float)
    sem = np.asarray(sems_deg, float)
    if not len(n) == len(theta) == len(sem):
        raise UserError("the size series needs one angle and one standard error per size")
    if len(np.unique(n)) < 3:
        raise UserError(f"the size fit needs at least 3 sizes, got {len(np.unique(n))}")
    if not (np.all(n > 0) and np.all(sem > 0)):
        raise UserError("the size fit needs positive bead counts and standard errors")
    x = n ** (-1 / 3)
    design = np.column_stack([np.ones_like(x), -x])
    weights = 1 / sem**2
    normal = design.T @ (design * weights[:, None])
    covariance = np.linalg.inv(normal)
    theta_inf, a = covariance @ (design.T @ (weights * theta))
    residuals = theta - design @ np.array([theta_inf, a])
    dof = len(n) - 2
    chi2 = float(np.sum(weights * residuals**2) / dof) if dof > 0 else math.nan
    scale = max(1.0, chi2) if dof > 0 else 1.0
    return SaturationFit(float(theta_inf), float(math.sqrt(covariance[0, 0] * scale)),
                         float(a), float(math.sqrt(covariance[1, 1] * scale)), chi2, len(n))


def has_saturated(angle_a, sem_a, angle_b, sem_b) -> bool:
    """True when two sizes' angles differ by less than STOP_DEG and by less than
    STOP_SEM_FACTOR standard errors of their difference."""
    difference = abs(angle_b - angle_a)
    return difference < STOP_DEG and difference < STOP_SEM_FACTOR * math.hypot(sem_a, sem_b)
