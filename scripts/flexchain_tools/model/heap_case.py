"""A heap case: protocol, chain length, friction, preset and seed, and the container sizes that
follow from it (the lift's tube, the pour's hopper and funnel, the lab funnel's)."""
import json
import math
from dataclasses import asdict, dataclass, replace
from typing import Optional

import numpy as np

from flexchain_tools.core.errors import UserError
from flexchain_tools.model.chain_builder import bead_volume
from flexchain_tools.model.presets import (PRESET_PROTOCOLS, PRESET_TUBE_DIAMETERS, PRESETS,
                                           Preset, bead_density, bead_diameter, gravity,
                                           with_stiffness)

PROTOCOLS = ("lift", "pour", "funnel")
# The pour's base: a disk with a rough layer of fixed beads on it (rough_base.py), or the bare
# disk (flat), which has only wall friction: free beads roll off it (docs/heaps.md, "Base").
BASES = ("rough", "flat")
# The pour forms a free cone of free beads and of chains of 4 and 12 beads (chains of 24 leave
# its funnel as a plug that stands as a dome, docs/heaps.md). A lifted column of chains of 12
# beads slumps up to H/D 4 and topples to one side at H/D 8 (sector spread 18-20 deg), see
# docs/validation.md.
DEFAULT_PROTOCOL = "pour"

# The packing fraction N V_bead / (pi R^2 H) of a column settled in the lift's tube of radius R,
# phi = bulk - wall * d0 / R, by chain length: (M, bulk, wall). Fitted through two settled
# columns per M, in tubes 7.0 and 15.0 bead diameters wide (docs/heaps.md, "Aspect ratio"); the
# tube radius for an aspect ratio follows from it, and every run reports the H/D it reached.
SETTLED_PACKING = ((1, 0.581, 0.166), (12, 0.503, 0.263), (24, 0.505, 0.366))

# The narrowest tube, in bead diameters: a column fewer beads across has the packing of its wall,
# not of the material, and a chain needs about 4 d to turn back inside it (its tightest U-turn is
# half its smallest loop, 5.85 mm between centres, plus a bead).
MIN_TUBE_DIAMETERS = 5.0
# The widest tube a lift may have (m): the model's source's widest cylinder is 104 mm.
MAX_TUBE_DIAMETER = 1.0


def settled_packing(chain_length: int, radius: float) -> float:
    """The packing fraction of a settled column of chains of `chain_length` in a tube of
    `radius` (m): SETTLED_PACKING, linear in M between its chain lengths."""
    lengths, bulk, wall = zip(*SETTLED_PACKING)
    return float(np.interp(chain_length, lengths, bulk)
                 - np.interp(chain_length, lengths, wall) * bead_diameter() / radius)


def tube_radius(n_beads: int, aspect_ratio: float, packing: float) -> float:
    """The radius R (m) of the tube in which n_beads beads settle at volume fraction `packing`
    into a column of aspect ratio H/D = aspect_ratio: N V_bead / packing = pi R^2 H, H = 2 R H/D."""
    volume = n_beads * bead_volume(bead_diameter())
    return (volume / (2 * math.pi * packing * aspect_ratio)) ** (1 / 3)



@dataclass(frozen=True)
class HeapCase:
    protocol: str
    chain_length: int
    mu: float
    preset: Preset
    seed: int = 1
    aspect_ratio: Optional[float] = None   # lift: the settled column's H/D; pour: None
    base: Optional[str] = None             # pour: one of BASES; lift: None (its floor plate)
    tube_diameter: Optional[float] = None  # lift: the tube's inner diameter (m), if given;
                                           # None: it follows from the beads and the H/D
    feed_beads: Optional[int] = None       # funnel: the beads poured into it at a time, whole
                                           # chains (the fed funnel); None: all at the start

    def validate(self):
        if self.protocol not in PROTOCOLS:
            raise UserError(f"--protocol must be one of {', '.join(PROTOCOLS)}, "
                            f"got {self.protocol!r}")
        if not (isinstance(self.chain_length, int) and self.chain_length >= 1):
            raise UserError(f"--chain-length M must be an integer >= 1, got {self.chain_length}")
        if not 0 <= self.mu <= 10:
            raise UserError(f"--mu must lie in [0, 10], got {self.mu}")
        if not (isinstance(self.preset.n_beads, int) and self.preset.n_beads >= 1):
            raise UserError(f"--beads must be an integer >= 1, got {self.preset.n_beads}")
        if self.preset.n_beads < self.chain_length:
            raise UserError(f"the case has {self.preset.n_beads} beads, fewer than one chain of "
                            f"{self.chain_length}")
        if self.preset.n_beads % self.chain_length:
            below = self.preset.n_beads - self.preset.n_beads % self.chain_length
            raise UserError(f"--beads {self.preset.n_beads} is not a whole number of chains of "
                            f"M = {self.chain_length}: use {below} or {below + self.chain_length}")
        if not 0 < self.preset.lift_speed <= 10:
            raise UserError(f"--lift-speed must lie in (0, 10] m/s, got {self.preset.lift_speed}")
        if self.protocol != "lift" and self.aspect_ratio is not None:
            raise UserError("--aspect-ratio sets the settled column of the lift protocol; "
                            f"the {self.protocol} has none")
        if self.protocol != "funnel" and self.feed_beads is not None:
            raise UserError(f"--feed-beads sets the portions poured into the lab's funnel "
                            f"(--protocol funnel); the {self.protocol} has no such funnel")
        if self.protocol == "pour":
            if self.base not in BASES:
                raise UserError(f"--base must be one of {', '.join(BASES)}, got {self.base!r}")
            return
        if self.base is not None:
            raise UserError(f"--base sets the pour's base; the {self.protocol} forms its heap "
                            "on the plate z = 0 (wall friction only)")
        if self.protocol == "funnel":
            self._validate_feed()
            return
        if not (self.aspect_ratio is not None and 0 < self.aspect_ratio < math.inf):
            raise UserError(f"--aspect-ratio H/D must be a positive number, got "
                            f"{self.aspect_ratio}")
        narrowest = MIN_TUBE_DIAMETERS * bead_diameter()
        if self.tube_diameter is not None:
            if not narrowest <= self.tube_diameter <= MAX_TUBE_DIAMETER:
                raise UserError(f"--tube-diameter must lie in [{1e3 * narrowest:g}, "
                                f"{1e3 * MAX_TUBE_DIAMETER:g}] mm ({MIN_TUBE_DIAMETERS:g} bead "
                                f"diameters to 1 m), got {1e3 * self.tube_diameter:g} mm")
            return
        radius, narrowest = container_radius(self), narrowest / 2
        if radius < narrowest:
            largest = (self.n_beads * bead_volume(bead_diameter())
                       / (2 * math.pi * settled_packing(self.chain_length, narrowest)
                          * narrowest**3))
            raise UserError(
                f"--aspect-ratio {self.aspect_ratio:g} with {self.n_beads} beads of M = "
                f"{self.chain_length} needs a tube {2e3 * radius:.2f} mm wide, narrower than "
                f"{MIN_TUBE_DIAMETERS:g} bead diameters ({2e3 * narrowest:g} mm): the packing "
                f"would be the wall's and chains could not turn back in it; for these beads "
                f"H/D must be at most {largest:.3g} (or use more --beads)")

    def _validate_feed(self):
        if self.feed_beads is None:
            return
        m = self.chain_length
        if not (isinstance(self.feed_beads, int) and m <= self.feed_beads <= self.n_beads):
            raise UserError(f"--feed-beads must be an integer from one chain ({m} beads) to the "
                            f"case's {self.n_beads} beads, got {self.feed_beads}")
        if self.feed_beads % m:
            below = self.feed_beads - self.feed_beads % m
            raise UserError(f"--feed-beads {self.feed_beads} is not a whole number of chains of "
                            f"M = {m}: use {max(below, m)} or {below + m}")

    @property
    def feed_chains(self) -> Optional[int]:
        """The chains of a fed funnel's portion; None: not fed."""
        return None if self.feed_beads is None else self.feed_beads // self.chain_length

    @property
    def bead_mass(self) -> float:
        """The mass of the case's beads (kg)."""
        return self.n_beads * bead_volume(bead_diameter()) * bead_density()

    @property
    def n_chains(self) -> int:
        return self.preset.n_beads // self.chain_length

    @property
    def n_beads(self) -> int:
        return self.preset.n_beads


def make_case(protocol, chain_length, mu, preset="default", seed=1, beads=None, lift_speed=None,
              kn=None, aspect_ratio=None, base=None, tube_diameter=None,
              feed_beads=None) -> HeapCase:
    """The case of a preset with the given overrides (None: the preset's); for the lift, the
    aspect ratio defaults to the preset's for this chain length, for the pour the base to
    rough; the funnel takes neither, nor a lift speed. A lift's tube_diameter (m) fixes the
    tube as the lab does: the beads then follow from the aspect ratio, or the aspect ratio from
    the beads (not both given). A preset that fixes its protocol and tube (PRESET_PROTOCOLS,
    PRESET_TUBE_DIAMETERS: the lab's experiment) gives them when protocol or tube_diameter is
    None, and refuses another protocol. Validated."""
    if preset in PRESET_PROTOCOLS:
        if protocol not in (None, PRESET_PROTOCOLS[preset]):
            raise UserError(f"--preset {preset} is a {PRESET_PROTOCOLS[preset]}: leave out "
                            f"--protocol {protocol}")
        protocol = PRESET_PROTOCOLS[preset]
    protocol = protocol or DEFAULT_PROTOCOL
    if protocol == "pour" and lift_speed is not None:
        raise UserError("--lift-speed sets the speed of the lift's tube; the pour has no lift")
    if protocol == "funnel" and lift_speed is not None:
        raise UserError("--lift-speed sets the speed of the lift's tube; the funnel rises "
                        "as the heap grows, at its own pace (docs/heaps.md)")
    if tube_diameter is not None:
        if protocol != "lift":
            raise UserError(f"--tube-diameter sets the lift's tube; the {protocol} has none")
        if beads is not None and aspect_ratio is not None:
            raise UserError("--tube-diameter with both --beads and --aspect-ratio: give one of "
                            "the two, the other follows from the tube (the lab fixes the tube "
                            "and sets the H/D by the mass it pours in)")
    case = _case_of(protocol, chain_length, mu, preset, seed, beads, lift_speed, kn,
                    aspect_ratio, base, tube_diameter, feed_beads)
    case.validate()
    return case


def _case_of(protocol, chain_length, mu, preset="default", seed=1, beads=None, lift_speed=None,
             kn=None, aspect_ratio=None, base=None, tube_diameter=None,
             feed_beads=None) -> HeapCase:
    p = PRESETS[preset]
    if tube_diameter is None and preset in PRESET_TUBE_DIAMETERS and protocol == "lift":
        # the preset's tube, filled with its beads unless the H/D or the beads are given
        tube_diameter = PRESET_TUBE_DIAMETERS[preset]
        if aspect_ratio is None and beads is None:
            beads = p.beads(chain_length)
    if kn is not None:
        p = with_stiffness(p, kn)
    if tube_diameter is not None and chain_length >= 1:
        # The tube and the beads make the case; its H/D is the one those beads settle to.
        if beads is None:
            aspect_ratio = p.aspect_ratio(chain_length) if aspect_ratio is None else aspect_ratio
            beads = beads_in_tube(tube_diameter, aspect_ratio, chain_length)
        aspect_ratio = tube_aspect_ratio(tube_diameter, beads, chain_length)
    p = replace(p, n_beads=p.beads(chain_length) if beads is None else beads)
    if lift_speed is not None:
        p = replace(p, lift_speed=lift_speed)
    if aspect_ratio is None and protocol == "lift":
        aspect_ratio = p.aspect_ratio(chain_length)
    if base is None and protocol == "pour":
        base = BASES[0]
    return HeapCase(protocol, chain_length, mu, p, seed, aspect_ratio, base, tube_diameter,
                    feed_beads)


def beads_in_tube(diameter: float, aspect_ratio: float, chain_length: int) -> int:
    """The whole chains of beads (at least one chain) that settle into a column of
    `aspect_ratio` H/D in a tube of `diameter` (m), at the settled packing of that tube."""
    radius = diameter / 2
    volume = math.pi * radius**2 * 2 * radius * aspect_ratio
    n = volume * settled_packing(chain_length, radius) / bead_volume(bead_diameter())
    return max(1, round(n / chain_length)) * chain_length


def tube_aspect_ratio(diameter: float, n_beads: int, chain_length: int) -> float:
    """The H/D of the column that n_beads beads settle into in a tube of `diameter` (m)."""
    radius = diameter / 2
    height = (n_beads * bead_volume(bead_diameter())
              / (settled_packing(chain_length, radius) * math.pi * radius**2))
    return height / diameter


# How a case's folder name writes a value that differs from its preset's case, by field (of
# HeapCase or its Preset), in the order the name lists them; other fields as <field><value>.
NAME_PARTS = {"n_beads": "N{}", "lift_speed": "v{}", "aspect_ratio": "ar{}", "kn": "kn{}",
              "base": "{}", "tube_diameter": "D{}mm", "feed_beads": "fed{}", "seed": "seed{}"}
# Fields that a name writes in other units than the case stores: the tube in mm.
NAME_SCALES = {"tube_diameter": 1e3}


def case_fields(case: HeapCase) -> dict:
    """The values that make a case, by field: those of HeapCase and of its Preset (the preset's
    name aside; the time step follows from kn)."""
    fields = {name: getattr(case, name) for name in HeapCase.__dataclass_fields__
              if name != "preset"}
    fields.update((name, getattr(case.preset, name)) for name in Preset.__dataclass_fields__
                  if name != "name")
    return fields


def case_name(case: HeapCase, replicas: int = 1) -> str:
    """The folder name of a case: protocol, M, mu, preset, then each value of the case that
    differs from the preset's own case (make_case(protocol, M, mu, preset)), as NAME_PARTS
    writes it, and the number of replicas unless it is 1. Two cases that differ in any value
    get different names; the preset's own case has none of these parts. In a tube of a given
    diameter the H/D follows from the beads, so the name gives the beads and the tube only."""
    own = case_fields(_case_of(case.protocol, case.chain_length, case.mu, case.preset.name))
    fields = case_fields(case)
    derived = {"aspect_ratio"} if case.tube_diameter is not None else set()
    name = f"{case.protocol}-M{case.chain_length}-mu{_text(case.mu)}-{case.preset.name}"
    for field in [*NAME_PARTS, *(f for f in fields if f not in NAME_PARTS)]:
        if fields[field] != own[field] and field not in derived:
            value = fields[field]
            if field in NAME_SCALES:
                value = float(f"{value * NAME_SCALES[field]:.12g}")
            name += "-" + NAME_PARTS.get(field, field + "{}").format(_text(value))
    if replicas != 1:
        name += f"-x{replicas}"
    return name


def _text(value) -> str:
    """A value for a folder name: a number as short as %g if that is the number (else its
    full digits); a table of pairs joined by '_'."""
    if isinstance(value, tuple):
        return "_".join(_text(v) for v in value)
    if isinstance(value, float):
        return f"{value:g}" if float(f"{value:g}") == value else repr(value)
    return str(value)


def container_radius(case: HeapCase) -> float:
    """The lift's tube (its given diameter, else lift_tube_radius); the pour's hopper
    (hopper_radius) or the funnel's (FunnelGeometry), where the chains are built."""
    if case.protocol == "pour":
        return hopper_radius(case.n_beads)
    if case.protocol == "funnel":
        return FunnelGeometry.of(case).hopper_radius
    if case.tube_diameter is not None:
        return case.tube_diameter / 2
    return lift_tube_radius(case.n_beads, case.aspect_ratio, case.chain_length)


def hopper_radius(n_beads: int) -> float:
    """The pour's hopper radius R (m), 20 mm for 4,800 beads and growing as the heap's size,
    N^(1/3)."""
    return 0.02 * (n_beads / 4800) ** (1 / 3)


# The material of a heap settles to a bulk volume fraction of about 0.5 (settled columns: 0.40
# to 0.56, SETTLED_PACKING); the pour's geometry is sized for the bulk volume N V_bead / 0.5.
BULK_PACKING = 0.5
# The pour's base holds a free cone as flat as FLATTEST_CONE_DEG with room to spare: its radius
# is BASE_MARGIN times that cone's base radius (docs/heaps.md, "The pour").
FLATTEST_CONE_DEG = 15.0
BASE_MARGIN = 1.2
# The funnel's orifice clears a cone as steep as STEEPEST_CONE_DEG (steeper than any heap here)
# by FUNNEL_CLEARANCE bead diameters.
STEEPEST_CONE_DEG = 60.0
FUNNEL_CLEARANCE = 4
FUNNEL_SLOPE_DEG = 60.0
# An orifice of 0.4 R (R = 9 mm) jammed chains of 12 beads.
ORIFICE_FRACTION = 0.75


def cone_radius(volume: float, angle_deg: float) -> float:
    """The base radius (m) of a cone of `volume` (m^3) whose flank rises at `angle_deg`."""
    return (3 * volume / (math.pi * math.tan(math.radians(angle_deg)))) ** (1 / 3)


def bulk_volume(n_beads: int) -> float:
    """The bulk volume (m^3) of n_beads beads at BULK_PACKING."""
    return n_beads * bead_volume(bead_diameter()) / BULK_PACKING


def steepest_heap_height(n_beads: int) -> float:
    """The height (m) of a cone of n_beads beads' bulk volume whose flank rises at
    STEEPEST_CONE_DEG: higher than any heap of them."""
    return (cone_radius(bulk_volume(n_beads), STEEPEST_CONE_DEG)
            * math.tan(math.radians(STEEPEST_CONE_DEG)))


def funnel_top_z(mouth_z: float, mouth_radius: float, radius: float) -> float:
    """The height (m) at which a FUNNEL_SLOPE_DEG funnel whose mouth of `mouth_radius` lies at
    `mouth_z` has widened to `radius`, the hopper's."""
    return mouth_z + (radius - mouth_radius) * math.tan(math.radians(FUNNEL_SLOPE_DEG))


@dataclass(frozen=True)
class PourGeometry:
    """The pour's walls (m): a hopper tube of `hopper_radius` above a funnel from
    `funnel_top` down to its orifice at `funnel_bottom`, and a base of `base_radius` at z = 0."""
    hopper_radius: float
    orifice_radius: float
    funnel_bottom: float
    funnel_top: float
    base_radius: float

    @classmethod
    def of(cls, case: HeapCase) -> "PourGeometry":
        d0 = bead_diameter()
        radius = hopper_radius(case.n_beads)
        orifice = ORIFICE_FRACTION * radius
        # the heap stands on the rough base's layer of beads, one diameter high
        bottom = (steepest_heap_height(case.n_beads) + FUNNEL_CLEARANCE * d0
                  + (d0 if case.base == "rough" else 0.0))
        top = funnel_top_z(bottom, orifice, radius)
        base = max(2 * radius,
                   BASE_MARGIN * cone_radius(bulk_volume(case.n_beads), FLATTEST_CONE_DEG))
        return cls(radius, orifice, bottom, top, base)


# The funnel protocol: the lab's funnel of the model's source (Sarate, Murthy and Sharma, Soft
# Matter 18, 2054 (2022)), which kept its tip about 2 cm above the heap's top as the heap grew,
# on a ceramic plate (here the plane z = 0 with wall friction, as the lift's plate).
FUNNEL_MOUTH_DIAMETER = 0.015   # m: the inner diameter of the funnel's mouth, its lower rim
FUNNEL_TIP_GAP = 0.02           # m: the tip above the plate at the start, and above the heap's top
# The tip is kept FUNNEL_TIP_GAP +- FUNNEL_RISE_STEP / 2 above the heap's top
# (inputs/funnel_rise.in): the funnel rises once the tip is less than FUNNEL_TIP_GAP -
# FUNNEL_RISE_STEP / 2 above the top, by one bead diameter or a little more, to
# FUNNEL_TIP_GAP + FUNNEL_RISE_STEP / 2 above it.
FUNNEL_RISE_STEP = 0.002        # m
# A rise speeds up at FUNNEL_RISE_ACCELERATION for half its time and slows down at it for the
# other half (2 mm in 0.04 s, 4 mm in 0.057 s): half of gravity, so that the funnel never throws
# what it holds, as a wall that jumps to a speed or stops dead would (a tap, which can break an
# arch), and what rests on its walls stays on them.
FUNNEL_RISE_ACCELERATION = 9.81 / 2   # m/s^2
# A bead slower than this can be the heap's top (inputs/funnel_heap.in): a bead of the stream
# that has fallen FUNNEL_TIP_GAP / 2 below the mouth moves at 0.44 m/s or more.
FUNNEL_TOP_SPEED = 0.1          # m/s
# Beverloo's discharge rate W = C rho_b sqrt(g) (D - k d)^(5/2) through the mouth D, for free
# beads at the bulk density rho_b = BULK_PACKING x the beads' density; the funnel's run may take
# FUNNEL_TIME_MARGIN times the discharge time of its beads beyond the pour's time limit.
BEVERLOO_C = 0.58
BEVERLOO_K = 1.5
FUNNEL_TIME_MARGIN = 4.0


def beverloo_discharge_time(n_beads: int, mouth_diameter: float) -> float:
    """The time (s) that n_beads free beads take to flow through an orifice of
    `mouth_diameter` (m) by Beverloo's rate (see BEVERLOO_C)."""
    d0 = bead_diameter()
    bead_mass = bead_density() * bead_volume(d0)
    rate = (BEVERLOO_C * BULK_PACKING * bead_density() * math.sqrt(9.81)
            * (mouth_diameter - BEVERLOO_K * d0) ** 2.5)
    return n_beads * bead_mass / rate


@dataclass(frozen=True)
class FunnelGeometry:
    """The funnel protocol's walls (m) at the start: a hopper tube of `hopper_radius` above a
    FUNNEL_SLOPE_DEG cone from `funnel_top` down to its mouth (radius `mouth_radius`) at
    `tip_z`, above the plate z = 0. The hopper and funnel rise together by at most `max_rise`,
    the height of the steepest cone (STEEPEST_CONE_DEG) of the heap's bulk volume: the room the
    domain leaves above them."""
    hopper_radius: float
    mouth_radius: float
    tip_z: float
    funnel_top: float
    max_rise: float

    @classmethod
    def of(cls, case: HeapCase) -> "FunnelGeometry":
        d0 = bead_diameter()
        mouth = FUNNEL_MOUTH_DIAMETER / 2
        # the pour's hopper for these beads, but wide enough that the funnel narrows to its
        # mouth by at least two bead diameters
        radius = max(hopper_radius(case.n_beads), mouth + 2 * d0)
        return cls(radius, mouth, FUNNEL_TIP_GAP, funnel_top_z(FUNNEL_TIP_GAP, mouth, radius),
                   steepest_heap_height(case.n_beads))


def lift_tube_radius(n_beads: int, aspect_ratio: float, chain_length: int) -> float:
    """The tube radius (m) in which n_beads beads of chains of `chain_length` settle into a
    column of `aspect_ratio` H/D. The packing depends a little on the radius (settled_packing):
    a fixed-point iteration, which contracts by about 0.1 per step."""
    radius = tube_radius(n_beads, aspect_ratio, settled_packing(chain_length, math.inf))
    for _ in range(20):
        radius = tube_radius(n_beads, aspect_ratio, settled_packing(chain_length, radius))
    return radius


def lift_to_collapse_ratio(settled_height: float, lift_speed: float) -> float:
    """How slow a lift is for its column: the time the tube takes to rise by the settled height H,
    H / v, over the column's collapse time sqrt(H / g), the time scale of a column's own fall;
    so sqrt(g H) / v. The model's source calls a lift quasi-static by this ratio; its lifts at
    1 mm/s of columns from a few cm to 1.6 m tall are at 350 to 2,500."""
    return math.sqrt(gravity() * settled_height) / lift_speed


def case_record(case: HeapCase) -> dict:
    """The case as JSON stores it (tuples become lists), to compare with a stored one; the
    preset's time step (which follows from its kn) is listed with it."""
    record = json.loads(json.dumps(asdict(case)))
    record["preset"]["dt"] = case.preset.dt
    return record
