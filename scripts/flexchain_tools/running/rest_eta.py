"""How many steps a phase that runs until the material is at rest has left.

The decks' rest check (inputs/run_until_rest.in) ends such a phase once the kinetic energy per
bead is below `rest_ke` at two consecutive checks of `check_steps`. Once the material has stopped
flowing, that energy falls about exponentially, more slowly as the heap creeps into place, with
jumps as beads rearrange. The estimate takes the mean decay rate since the phase's most
energetic thermo line (from it to the mean of ln(energy) over the last check) and extrapolates
it down to the threshold, plus one check for the second check below it; within the phase's
bound, and one check once the energy is below the threshold. While the energy has not fallen
from its peak for a check there is no estimate: the lift's settle and rest then expect as many
steps again as they have run (lift_eta.py), the pour and the funnel none while their material
still flows (PourEta).
docs/heaps.md ("Progress") gives how close it came on recorded runs.
"""
import math
import re
from collections import deque
from dataclasses import dataclass, field
from typing import Optional

from flexchain_tools.core.checkout import INPUTS
from flexchain_tools.running.run_log import liggghts_thermo_name

# The columns of inputs/heap_output.in's thermo_style that the estimates follow, as LIGGGHTS
# prints them: the highest bead and the kinetic energy per bead.
ZMAX = liggghts_thermo_name("c_zmax")
KE_PER_BEAD = liggghts_thermo_name("v_ke_per_bead")
# inputs/in.heap_funnel's: the beads above the funnel's tip
IN_FUNNEL = liggghts_thermo_name("c_in_funnel")


def deck_default(name, deck=INPUTS / "heap_output.in") -> float:
    """The default of `variable <name> index <value>` in a deck file."""
    found = re.search(rf"^variable\s+{name}\s+index\s+(\S+)", deck.read_text(), re.MULTILINE)
    return float(found.group(1))


def rest_check(variables: dict) -> tuple:
    """(check_steps, rest_ke) of a run's rest check from its deck variables (deck.vars): the
    decks' defaults (inputs/heap_output.in) unless the run sets them."""
    dt = float(variables["dt"])
    check_time = float(variables.get("check_time", deck_default("check_time")))
    return math.ceil(check_time / dt), float(variables.get("rest_ke", deck_default("rest_ke")))


class ThermoLines:
    """Follows the heap decks' thermo output in LIGGGHTS's screen lines: the last row's step,
    highest bead and kinetic energy per bead."""

    def __init__(self):
        self.columns = None          # the last thermo header's names
        self.row = None              # the last row, {column: text}: a new dict for each row
        self.step = None
        self.zmax = None
        self.ke = None

    def feed(self, line) -> bool:
        """Reads a screen line; True if it was a thermo row."""
        fields = line.split()
        if fields[:1] == ["Step"]:
            self.columns = fields
        elif self.columns and len(fields) == len(self.columns) and fields[0].isdigit():
            row = self.row = dict(zip(self.columns, fields))
            self.step = int(row["Step"])
            self.zmax = float(row[ZMAX]) if ZMAX in row else self.zmax
            self.ke = float(row[KE_PER_BEAD]) if KE_PER_BEAD in row else self.ke
            return True
        return False


@dataclass
class RestEstimate:
    """Fed the (step, kinetic energy per bead) of a phase's thermo lines (add), gives the steps
    that the phase has left (steps_left)."""
    rest_ke: float             # J per bead, the rest threshold
    check_steps: int           # steps of one rest check
    last_ke: Optional[float] = None
    peak: Optional[tuple] = None                      # (step, ln energy) of the most energetic
    recent: deque = field(default_factory=deque)      # (step, ln energy) over the last check

    def add(self, step: int, ke: float):
        self.last_ke = ke
        if ke <= 0:                  # at rest: nothing to fit
            return
        point = (step, math.log(ke))
        if self.peak is None or point[1] >= self.peak[1]:
            self.peak = point
        self.recent.append(point)
        while self.recent[0][0] < step - self.check_steps:
            self.recent.popleft()

    def clear(self):
        """Forget the samples: a new phase starts."""
        self.last_ke = self.peak = None
        self.recent.clear()

    def decay_steps(self) -> Optional[float]:
        """Steps from the last line until the energy reaches the threshold at the mean rate of
        decay since the peak, or None if it has not fallen from it over at least a check. The
        last check's mean of ln(energy) stands at its mean step: for an exponential decay the
        estimate is exact."""
        if not self.recent:
            return None
        mean_step = sum(s for s, _ in self.recent) / len(self.recent)
        log_now = sum(v for _, v in self.recent) / len(self.recent)
        fallen, steps = self.peak[1] - log_now, mean_step - self.peak[0]
        if fallen <= 0 or steps < self.check_steps:
            return None
        to_rest = (log_now - math.log(self.rest_ke)) * steps / fallen
        return max(0.0, to_rest - (self.recent[-1][0] - mean_step))

    def steps_left(self, done: int, bound: int) -> Optional[float]:
        """Steps left of the phase, which has run `done` steps and ends at `bound` at the
        latest; None while the energy has not fallen from its peak (decay_steps)."""
        if self.last_ke is not None and self.last_ke < self.rest_ke:
            return min(self.check_steps, max(0, bound - done))
        decay = self.decay_steps()
        return None if decay is None else min(decay + self.check_steps, max(0, bound - done))

    def steps_left_or_as_long_again(self, done: int, bound: int) -> float:
        """steps_left, or while that is None, as many steps again as the phase has run (at
        least a check, within the bound)."""
        left = self.steps_left(done, bound)
        return (min(max(self.check_steps, done), max(0, bound - done)) if left is None
                else left)

class PourEta:
    """The estimate of a pour or a funnel (inputs/in.heap_pour, in.heap_funnel): one phase of rest
    checks from step 0 to rest, at most `max_steps`. Fed LIGGGHTS's screen lines (feed), gives
    the steps the run has left (remaining). While material still flows out of the hopper
    (`flowing`, of a thermo row) there is none: how long the flow lasts is not in the energy,
    which stays high while it does. From the first row without flow on, the energy's decay
    (RestEstimate) gives it; a flow that an arch stops for good leaves the bound alone."""

    def __init__(self, variables: dict, max_steps: int, flowing):
        self.max_steps = max_steps
        self.flowing = flowing
        self.flow_end = None         # the step of the first row without flow
        self.thermo = ThermoLines()
        check_steps, rest_ke = rest_check(variables)
        self.until_rest = RestEstimate(rest_ke, check_steps)

    @property
    def flow_over(self) -> bool:
        return self.flow_end is not None

    def feed(self, line):
        if self.thermo.feed(line) and self.thermo.ke is not None:
            self.add_row()

    def add_row(self):
        """Takes in the thermo row just read."""
        if not self.flow_over:
            if self.flowing(self.thermo.row):
                return
            self.flow_end = self.thermo.step
        self.until_rest.add(self.thermo.step, self.thermo.ke)

    def remaining(self) -> Optional[float]:
        if not self.flow_over:
            return None
        return self.until_rest.steps_left(self.thermo.step, self.max_steps)


def pour_eta(variables: dict, max_steps: int, funnel_bottom: float) -> PourEta:
    """The pour's: its material flows while a bead is at or above the funnel's bottom (m)."""
    return PourEta(variables, max_steps, lambda row: float(row[ZMAX]) >= funnel_bottom)


# The time from the funnel's emptying to rest: a share of the flow's time (from the flow reaching
# the mouth to the funnel empty), at least a floor. Over the 29 fed funnels of 3,360 chain beads
# and 1,657 single beads in docs/validation (lab-calibration-M12, lab-funnel-fed,
# lab-funnel-predictions) the share was 0.15-0.91, median 0.35; small funnels rest in about the
# floor whatever their flow (0.16 and 0.22 s for 800 single beads and 720 beads of M = 12;
# docs/heaps.md, "Progress").
FUNNEL_REST_SHARE = 0.35
FUNNEL_REST_TIME_MIN = 0.15      # s
# The first beads out drain faster than the rest (a fed funnel's first portion by a quarter):
# the flow's mean rate counts once this share of the beads above the tip has left.
FUNNEL_SHARE_BEFORE_RATE = 0.25


class FunnelEta(PourEta):
    """The lab's funnel's (inputs/in.heap_funnel): its material flows while a bead is above the
    funnel's tip (`c_in_funnel`, a fed funnel's portions still waiting among them). It flows out
    through the mouth at a nearly steady rate on the whole, in spurts within a check, so once
    FUNNEL_SHARE_BEFORE_RATE of the beads have left, the beads left at the mean rate since the
    flow reached the mouth (the last row at the full count) give the steps to the funnel's end,
    and rest_steps those from there to rest. While the count has not fallen over the last check
    (the flow has not reached the mouth, or an arch holds it), there is no estimate. Once the
    funnel is empty, the rest is expected rest_steps after it, and past that the energy's decay
    gives it (PourEta)."""

    def __init__(self, variables: dict, max_steps: int):
        super().__init__(variables, max_steps, lambda row: float(row[IN_FUNNEL]) > 0)
        self.least_rest_steps = FUNNEL_REST_TIME_MIN / float(variables["dt"])
        self.full = None             # (step, beads above the tip) of the last row before the flow
        self.counts = deque()        # (step, beads above the tip) over the last check

    def add_row(self):
        step, count = self.thermo.step, float(self.thermo.row[IN_FUNNEL])
        if self.full is None or (not self.flow_over and count >= self.full[1]):
            self.full = (step, count)    # the first row too: a run resumed once it was empty
        super().add_row()
        if self.flow_over:
            return
        self.counts.append((step, count))
        # the lines of the last check, and the one before them
        while len(self.counts) > 1 and self.counts[1][0] <= step - self.until_rest.check_steps:
            self.counts.popleft()

    def remaining(self) -> Optional[float]:
        bound = max(0, self.max_steps - (self.thermo.step or 0))
        if self.flow_over:
            expected = (self.flow_end + self.rest_steps(self.flow_end - self.full[0])
                        - self.thermo.step)
            return min(expected, bound) if expected > 0 else super().remaining()
        if not self.counts:
            return None
        (first, before), (step, now) = self.counts[0], self.counts[-1]
        start, full = self.full
        if (step - first < self.until_rest.check_steps or now >= before
                or now > (1 - FUNNEL_SHARE_BEFORE_RATE) * full):
            return None
        to_empty = now * (step - start) / (full - now)
        return min(to_empty + self.rest_steps(step + to_empty - start), bound)

    def rest_steps(self, flow_steps) -> float:
        """The steps from the funnel's emptying to rest expected after a flow of `flow_steps`."""
        return max(self.least_rest_steps, FUNNEL_REST_SHARE * flow_steps)
