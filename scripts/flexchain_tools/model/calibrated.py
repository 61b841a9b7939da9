"""The calibrated mu of each chain-length group and the lab case it was calibrated on.

The model's source calibrates mu_s = mu_r twice: once for single beads (M = 1) and once for all
chains (M >= 2), against the lab's angles of repose (docs/validation.md, "Calibration"). `heap`
uses a group's mu when --mu is not given, and, on the default preset with neither --protocol nor
--base, the case it was calibrated on: `heap -M 1` is then the lab's lift of single beads, `heap`
(and -M 4, -M 24) the lab's funnel fed with chains.
"""
from dataclasses import dataclass
from typing import Optional


@dataclass(frozen=True)
class CalibratedCase:
    """A lab case and the mu that brings its angle of repose to the lab's; the case's options
    that heap takes from it (None where the preset's stand)."""
    group: str            # "single beads" or "chains"
    chain_length: int     # the M calibrated on
    protocol: str
    mu: float
    target_angle_deg: float
    study: str            # the calibration's folder in docs/validation
    tube_diameter: Optional[float] = None   # m, lift: the tube's inner diameter
    aspect_ratio: Optional[float] = None    # lift: H/D of the settled column
    lift_speed: Optional[float] = None      # m/s, lift
    beads: Optional[int] = None             # funnel: the fill, in beads
    feed_beads: Optional[int] = None        # funnel: poured in portions of this many beads

    def beads_for(self, chain_length: int) -> Optional[int]:
        """The fill for chains of `chain_length`: the nearest whole number of chains."""
        return None if self.beads is None else whole_chains(self.beads, chain_length)

    def feed_beads_for(self, chain_length: int, beads: int) -> Optional[int]:
        """The portion for chains of `chain_length`: the nearest whole number of chains, at
        most the fill of `beads`."""
        if self.feed_beads is None:
            return None
        return min(whole_chains(self.feed_beads, chain_length), beads)


CALIBRATED = {
    "single beads": CalibratedCase("single beads", 1, "lift", mu=0.272,
                                   target_angle_deg=33.0, study="lab-calibration-M1",
                                   tube_diameter=0.016, aspect_ratio=4.0, lift_speed=0.005),
    "chains": CalibratedCase("chains", 12, "funnel", mu=0.111, target_angle_deg=41.0,
                             study="lab-calibration-M12", beads=3360, feed_beads=240),
}


def whole_chains(beads: int, chain_length: int) -> int:
    """`beads` rounded to the nearest whole number of chains, at least one chain."""
    return chain_length * max(1, round(beads / chain_length))


def group_of(chain_length: int) -> str:
    return "single beads" if chain_length == 1 else "chains"


def calibrated_case(chain_length: int) -> CalibratedCase:
    """The calibration of the group of `chain_length`."""
    return CALIBRATED[group_of(chain_length)]


def describe_calibration(case: CalibratedCase) -> str:
    """The calibrated case in a few words, e.g. for --help."""
    if case.protocol == "lift":
        method = (f"a lift at D = {1e3 * case.tube_diameter:g} mm, H/D {case.aspect_ratio:g}, "
                  f"{1e3 * case.lift_speed:g} mm/s")
    else:
        method = (f"the lab's funnel, {case.beads:,} beads fed {case.feed_beads} at a time "
                  f"(whole chains nearest these)")
    return f"{case.group}, {method}, mu = {case.mu:g}"
