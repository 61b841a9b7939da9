"""The calibrated mu of each chain-length group and the lab case it was calibrated on.

The model's source calibrates mu_s = mu_r twice: once for single beads (M = 1) and once for all
chains (M >= 2), against the lab's angles of repose (docs/validation.md, "Calibration"). `heap`
uses a group's mu when --mu is not given, and, on the default preset with neither --protocol nor
--base, the case it was calibrated on: `heap -M 1` is then the lab's lift of single beads.
"""
from dataclasses import dataclass
from typing import Optional

# mu where a group has no calibration yet (the chains: the lab's full 1.2 kg gives chains of 12
# cones, but 3 seeds scatter by 6.3 deg, docs/validation.md)
UNCALIBRATED_MU = 0.3


@dataclass(frozen=True)
class CalibratedCase:
    """A lab case and the mu that brings its angle of repose to the lab's."""
    group: str            # "single beads" or "chains"
    protocol: str
    tube_diameter: float  # m
    aspect_ratio: float   # H/D of the settled column
    lift_speed: float     # m/s
    mu: float
    target_angle_deg: float
    study: str            # the calibration's folder in docs/validation


CALIBRATED = {
    "single beads": CalibratedCase("single beads", "lift", tube_diameter=0.016,
                                   aspect_ratio=4.0, lift_speed=0.005, mu=0.272,
                                   target_angle_deg=33.0, study="lab-calibration-M1"),
}


def group_of(chain_length: int) -> str:
    return "single beads" if chain_length == 1 else "chains"


def calibrated_case(chain_length: int) -> Optional[CalibratedCase]:
    """The calibration of the group of `chain_length`, or None if it has none yet."""
    return CALIBRATED.get(group_of(chain_length))


def describe_calibration(case: CalibratedCase) -> str:
    """The calibrated case in a few words, e.g. for --help."""
    return (f"{case.group}, a {case.protocol} at D = {1e3 * case.tube_diameter:g} mm, H/D "
            f"{case.aspect_ratio:g}, {1e3 * case.lift_speed:g} mm/s, mu = {case.mu:g}")


def default_mu(chain_length: int) -> float:
    case = calibrated_case(chain_length)
    return UNCALIBRATED_MU if case is None else case.mu
