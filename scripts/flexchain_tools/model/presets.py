"""The presets of a heap case (size and numerics) and the model's bead they are computed for.

Costs scale with beads x steps (docs/heaps.md, "Presets"). The bead's diameter and density come
from inputs/model.settings, read when first needed: importing this module (as the command line
does for its help) needs no checkout.
"""
import functools
import math
from dataclasses import dataclass, replace

import numpy as np

from flexchain_tools.core.errors import UserError
from flexchain_tools.model.chain_builder import bead_volume
from flexchain_tools.model.model_settings import read_model_settings


@functools.lru_cache(maxsize=None)
def _model_constants() -> tuple:
    settings = read_model_settings()
    return settings["d0"], settings["density"], settings["gravity"]


def bead_diameter() -> float:
    """d0 (m) of inputs/model.settings, read when first needed: importing this module (as the
    command line does for its help) needs no checkout."""
    return _model_constants()[0]


def bead_density() -> float:
    """The beads' density (kg/m^3) of inputs/model.settings."""
    return _model_constants()[1]


def gravity() -> float:
    """The acceleration of gravity (m/s^2) of inputs/model.settings."""
    return _model_constants()[2]


# The lift deck's settle: the loose fill falls and comes to rest at SETTLE_KN (with the time step
# that it allows), then relaxes at the run's own stiffness for up to MAX_RELAX_TIME.
SETTLE_KN = 1.0e4       # N/m
MAX_RELAX_TIME = 0.1    # s


# PROVISIONAL: the settled column's aspect ratio H/D by chain length M, (M, H/D) pairs, for
# every preset. The measured transition (`scripts/flexchain transition`, 2,400 beads,
# docs/validation.md) puts the critical H/D at 7.9 for M = 12 and 7.8 for M = 24, and the
# columns above it topple into lopsided mounds: at the values below, lifts of chains slump
# (partial), and the pour is the default protocol. They wait for the refined transition map
# (M = 4, H/D 6 and 12, replicas).
PROVISIONAL_ASPECT_RATIOS = ((1, 1.0), (4, 1.5), (12, 3.0), (24, 4.0))


def by_chain_length(table, chain_length) -> float:
    """The value of a ((M, value), ...) table at `chain_length`: linear between the listed chain
    lengths, the end values beyond them."""
    lengths, values = zip(*table)
    return float(np.interp(chain_length, lengths, values))


@dataclass(frozen=True)
class Preset:
    """The size and numerics of a case. Costs scale with beads x steps (see docs/heaps.md)."""
    name: str
    n_beads: int              # a case's beads; a preset's may be a table ((M, N), ...) by M
    aspect_ratios: tuple      # lift: the settled column's H/D by chain length, ((M, H/D), ...)
    kn: float                 # contact stiffness k_n = k_s, also the link's k_nt2 and k_c (N/m)
    lift_speed: float         # (m/s)
    max_settle_time: float    # (s) settle in the tube; pour: added to max_rest_time
    max_rest_time: float      # (s) heap at rest after the lift; pour: the whole pour
    dump_time: float          # (s) between dumps
    restart_time: float       # (s) between periodic restarts: what a stopped run can lose

    @property
    def dt(self) -> float:
        """The time step (s): stable_time_step(kn), so that a case is known by its stiffness."""
        return stable_time_step(self.kn)

    def aspect_ratio(self, chain_length: int) -> float:
        return by_chain_length(self.aspect_ratios, chain_length)

    def beads(self, chain_length: int) -> int:
        """The preset's bead count for chains of `chain_length`: the whole chains that fit in
        its count (the count itself if that is less than one chain, or if the chain length is
        not a valid one: a case refuses both)."""
        n = (self.n_beads if isinstance(self.n_beads, int)
             else int(round(by_chain_length(self.n_beads, chain_length))))
        return n - n % chain_length if 1 <= chain_length <= n else n


# The default pour's beads by chain length: the smallest of 4,800 and 9,600 beads whose heap at
# mu = 0.3 was a free pile (docs/heaps.md, "Presets"): chains of 12 on 4,800 beads scattered by
# 7.2 deg over the sectors, chains of 24 on 9,600 beads formed a dome with a flat top.
DEFAULT_BEADS = ((1, 4800), (4, 4800), (12, 9600), (24, 4800))

# The lab's own experiment (the model's source, docs/cluster.md): 1.2 kg of its 2 mm brass
# beads, about 34,000, in its 16 mm cylinder, lifted at its 1 mm/s: a column about 1.5 m tall.
# Dumps every 10 s of the lift's 1,700 s; a restart every 1 s (1.2e5 steps, about 13 min on 2
# ranks of a 2-core workstation), so that a stopped run loses little.
LAB_FULL_BEADS = 34000

PRESETS = {
    "quick": Preset("quick", n_beads=720, aspect_ratios=PROVISIONAL_ASPECT_RATIOS,
                    kn=1e5, lift_speed=0.15,
                    max_settle_time=0.4, max_rest_time=0.6, dump_time=0.05, restart_time=0.05),
    "default": Preset("default", n_beads=DEFAULT_BEADS, aspect_ratios=PROVISIONAL_ASPECT_RATIOS,
                      kn=1e4, lift_speed=0.05,
                      max_settle_time=0.6, max_rest_time=1.5, dump_time=0.1, restart_time=0.1),
    "paper": Preset("paper", n_beads=40000, aspect_ratios=PROVISIONAL_ASPECT_RATIOS,
                    kn=1e6, lift_speed=0.02,
                    max_settle_time=1.0, max_rest_time=3.0, dump_time=0.1, restart_time=0.1),
    "lab-full": Preset("lab-full", n_beads=LAB_FULL_BEADS,
                       aspect_ratios=PROVISIONAL_ASPECT_RATIOS, kn=1e4, lift_speed=0.001,
                       max_settle_time=2.0, max_rest_time=3.0, dump_time=10.0, restart_time=1.0),
}
# What a preset fixes beyond its size and numerics: the lab's experiment is a lift in its
# 16 mm cylinder (m), which its beads fill to the H/D they settle to.
PRESET_PROTOCOLS = {"lab-full": "lift"}
PRESET_TUBE_DIAMETERS = {"lab-full": 0.016}


def stable_time_step(kn: float) -> float:
    """dt = 0.2*sqrt(m/(2 k_n)) for the model's bead, to two digits (s)."""
    mass = bead_density() * bead_volume(bead_diameter())
    return float(f"{0.2 * math.sqrt(mass / (2 * kn)):.2g}")


def with_stiffness(preset: Preset, kn: float) -> Preset:
    """The preset at another contact stiffness k_n = k_s (also the links' k_nt2 and k_c); its
    time step follows (Preset.dt)."""
    if not (kn > 0 and math.isfinite(kn)):
        raise UserError(f"--kn must be a positive stiffness (N/m), got {kn}")
    return replace(preset, kn=float(kn))


@dataclass(frozen=True)
class SoftSettle:
    kn: float   # N/m: contacts, and the links' k_nt2 and k_c
    dt: float   # s


def soft_settle(preset: Preset) -> SoftSettle:
    """The stiffness and time step of the lift deck's settle (phase 1a): SETTLE_KN, or the
    preset's own stiffness if that is softer. The settled column then relaxes for up to
    MAX_RELAX_TIME at the preset's stiffness (1b)."""
    if preset.kn <= SETTLE_KN:
        return SoftSettle(preset.kn, preset.dt)
    return SoftSettle(SETTLE_KN, stable_time_step(SETTLE_KN))

