"""How many steps a lift has left: the estimate behind the progress line's ETA.

A lift's phases end when the material is at rest or clear of the tube, so their lengths are not
known in advance; the deck's step limit is a bound that a collapsing column stays far below.
The estimate follows what the deck does:
- the settle runs until the fill is at rest, at most `max_settle_steps` (running/rest_eta.py),
  and the short relax after it is counted as nothing;
- the lift ends once the tube's bottom, rising `lift_speed * dt` a step from 0, is 2 bead
  diameters above the highest bead (c_zmax). A column that collapses as the tube rises drains
  into a heap that the tube clears at that heap's height; until the tube has risen that far,
  the end height is taken as that of a cone of the column's volume at `angle_deg` (the lab's
  angle where the chain length's group was calibrated on the lift, so 33 deg for single beads;
  else 35 deg),
  h = (3 R^2 H tan^2(angle))^(1/3) (R the tube's radius, H the settled column's height), or
  the highest bead if that is lower. A column of chains stands in the tube until its exposed
  foot gives way: the whole column then falls into a heap below the tube's bottom, and the lift
  ends; the slower the lift, the sooner. So for chains (M > 1) the tube is expected to rise
  by `standing_rise` (at most the column's height plus the 2 diameters), unless the cone's end
  is higher. Once the
  tube is above that end, the highest bead of each thermo line is the end height: a column
  that still stands, or fell over high, is followed as it is.
- the rest, like the settle, runs until the kinetic energy per bead is below the threshold at
  two checks of `check_steps`: running/rest_eta.py extrapolates the energy's decay, within the
  rest's bound. Until the rest starts it is counted as one check.
docs/heaps.md ("Progress") gives how close it came on recorded lifts.
"""
import math
import re
from dataclasses import dataclass
from typing import Optional

from flexchain_tools.model.calibrated import calibrated_case
from flexchain_tools.model.presets import bead_diameter
from flexchain_tools.running.rest_eta import RestEstimate, ThermoLines, rest_check

# The lift's phases in the order of the deck (inputs/in.heap_lift).
SETTLE_PHASES = ("setup", "settle", "relax")
# The expected heap's angle where the group was not calibrated on the lift (the chains were, on
# the funnel: their lifted columns stand and fall rather than drain into the lab's cone).
DEFAULT_CONE_ANGLE_DEG = 35.0
# The tube's rise, in tube diameters, at which a column of chains gave way grows with the
# column's aspect ratio: the columns of M = 12 in the 16 mm tube at mu = 0.3 ended their lift
# 66 mm up (4.1 D) at H/D 10 (40 mm/s) and 20 (20 mm/s), 76-78 mm (4.8 D) at H/D 40 and 110 mm
# (6.9 D) at H/D 93 (20 mm/s; docs/heaps.md, "Progress"). The rise is taken as the line through
# the last two, and at least 4.1 D.
STANDING_DIAMETERS_MIN = 4.1
STANDING_DIAMETERS_AT_ZERO = 3.24
STANDING_DIAMETERS_PER_ASPECT = 0.039
# A slower lift gives the foot time to give way sooner: at 5 mm/s the columns of M = 12 (H/D 1
# to 16, 16 mm tube) gave way with the tube sqrt(H D) up, within 7% (H the settled height).
# Faster, that rise grows as the speed to the power SLOW_RISE_EXPONENT, drawn through the
# column of H/D 10 lifted at 40 mm/s (66 mm up); the lower of this and the line above counts.
SLOW_RISE_SPEED = 0.005      # m/s
SLOW_RISE_EXPONENT = 0.13
_SETTLED = re.compile(r"^flexchain: settled column height (\S+) m")


@dataclass(frozen=True)
class LiftSchedule:
    dt: float                 # s, the experiment's time step
    lift_speed: float         # m/s
    bead_diameter: float      # m
    tube_radius: float        # m
    column_height: float      # m, the settled column's expected height (until the deck says)
    max_settle_steps: int
    check_steps: int          # steps of one rest check
    max_rest_steps: int
    rest_ke: float            # J per bead, the rest threshold
    angle_deg: float = DEFAULT_CONE_ANGLE_DEG   # the cone the column is expected to form
    chain_length: int = 1     # M: a column of chains stands until its foot gives way

    def cone_height(self, column_height) -> float:
        """The height of a cone of the column's volume at angle_deg, at most the column's."""
        tan = math.tan(math.radians(self.angle_deg))
        return min(column_height, (3 * self.tube_radius ** 2 * column_height * tan ** 2) ** (1 / 3))

    def standing_rise(self, column_height) -> float:
        """The tube's rise (m) at which a column of chains of that height is expected to give
        way."""
        diameter = 2 * self.tube_radius
        diameters = max(STANDING_DIAMETERS_MIN, STANDING_DIAMETERS_AT_ZERO
                        + STANDING_DIAMETERS_PER_ASPECT * column_height / diameter)
        slow = (math.sqrt(column_height * diameter)
                * (self.lift_speed / SLOW_RISE_SPEED) ** SLOW_RISE_EXPONENT)
        return min(diameters * diameter, slow)

    def lift_end(self, column_height) -> float:
        """The tube's expected rise at the end of the lift (m): 2 diameters above the cone, or
        for chains the height at which the column's foot gives way, if that is higher (at most
        2 diameters above the column)."""
        end = self.cone_height(column_height) + 2 * self.bead_diameter
        if self.chain_length > 1:
            standing = min(self.standing_rise(column_height),
                           column_height + 2 * self.bead_diameter)
            end = max(end, standing)
        return end


def lift_schedule(variables: dict, chain_length: int = 1) -> LiftSchedule:
    """The schedule of a lift run of chains of `chain_length` from its deck variables
    (deck.vars)."""
    number = {name: float(value) for name, value in variables.items()
              if re.fullmatch(r"[-+0-9.eE]+", str(value))}
    dt, settle_dt = number["dt"], number.get("settle_dt", number["dt"])
    radius = number["cylinder_radius"]
    calibration = calibrated_case(chain_length)
    check_steps, rest_ke = rest_check(variables)
    return LiftSchedule(
        dt=dt, lift_speed=number["lift_speed"], bead_diameter=bead_diameter(),
        tube_radius=radius, column_height=2 * radius * number["target_aspect_ratio"],
        max_settle_steps=math.ceil(number["max_settle_time"] / settle_dt),
        check_steps=check_steps, max_rest_steps=math.ceil(number["max_rest_time"] / dt),
        rest_ke=rest_ke, chain_length=chain_length,
        angle_deg=(calibration.target_angle_deg if calibration.protocol == "lift"
                   else DEFAULT_CONE_ANGLE_DEG))


class LiftEta:
    """Fed LIGGGHTS's screen lines (feed), gives the steps the lift has left (remaining)."""

    def __init__(self, schedule: LiftSchedule):
        self.schedule = schedule
        self.phase = "setup"
        self.column_height = schedule.column_height
        self.thermo = ThermoLines()
        self.rest_start = None
        self.until_rest = RestEstimate(schedule.rest_ke, schedule.check_steps)

    @property
    def step(self) -> int:
        """Of the phase's step count (the experiment's from 0), the last thermo row's."""
        return self.thermo.step or 0

    @property
    def zmax(self):
        return self.thermo.zmax

    @property
    def ke(self):
        return self.thermo.ke

    def feed(self, line):
        settled = _SETTLED.match(line)
        if settled:
            self.column_height = float(settled.group(1))
            return
        mark = re.match(r"flexchain: (\w+)", line)
        if mark:
            if mark.group(1) in ("settle", "relax", "lift", "rest"):
                self.phase = mark.group(1)
                self.until_rest.clear()
                if self.phase == "rest":
                    self.rest_start = self.step
            return
        if self.thermo.feed(line) and self.thermo.ke is not None:
            self.until_rest.add(self.step, self.thermo.ke)

    def _lift_steps_left(self, lifted) -> float:
        s = self.schedule
        end = s.lift_end(self.column_height)
        if self.zmax is not None and (lifted > end or self.zmax + 2 * s.bead_diameter < end):
            end = self.zmax + 2 * s.bead_diameter
        return max(0.0, end - lifted) / (s.lift_speed * s.dt)

    def _rest_steps_left(self) -> float:
        if self.phase != "rest":
            return self.schedule.check_steps
        return self.until_rest.steps_left_or_as_long_again(self.step - self.rest_start,
                                                           self.schedule.max_rest_steps)

    def remaining(self) -> Optional[float]:
        """Steps left to the end of the run (of the phases' own step counts)."""
        s = self.schedule
        if self.phase in SETTLE_PHASES:
            settle_left = 0
            if self.phase == "settle":
                settle_left = self.until_rest.steps_left_or_as_long_again(self.step,
                                                                          s.max_settle_steps)
            return settle_left + self._lift_steps_left(0.0) + self._rest_steps_left()
        if self.phase == "lift":
            lifted = self.step * s.lift_speed * s.dt
            return self._lift_steps_left(lifted) + self._rest_steps_left()
        return self._rest_steps_left()
