"""The estimate of the steps left of a phase that runs until the material is at rest
(running/rest_eta.py): the extrapolated decay of the kinetic energy, worked out here from the
energy's own formula, and the pour's progress line that uses it."""
import io
import math

import pytest

from flexchain_tools.running.deck_runner import Progress, steps_estimate
from flexchain_tools.running.lift_eta import LiftEta
from flexchain_tools.running.rest_eta import (FUNNEL_REST_SHARE, FUNNEL_REST_TIME_MIN,
                                               FUNNEL_SHARE_BEFORE_RATE, PourEta,
                                               RestEstimate, rest_check)

CHECK = 1000                 # steps of a rest check
REST_KE = 1e-10              # J per bead
THERMO = 200                 # steps between thermo lines
HEADER = "    Step    Atoms             ke           erot       ke_per_b           zmax "


def decaying(step, peak_step=10000, peak_ke=1e-5, rate=2e-4):
    """An energy that rises linearly to its peak and then falls exponentially at `rate` a step."""
    if step <= peak_step:
        return peak_ke * max(step, 1) / peak_step
    return peak_ke * math.exp(-rate * (step - peak_step))


def fed(until, energy=decaying, start=0):
    estimate = RestEstimate(REST_KE, CHECK)
    for step in range(start, until + 1, THERMO):
        estimate.add(step, energy(step))
    return estimate


def test_an_exponential_decay_is_extrapolated_exactly_to_the_threshold_plus_a_check():
    for now in (13000, 30000, 50000):
        # ln(1e-5 / 1e-10) / 2e-4 steps after the peak the energy is at the threshold
        at_threshold = 10000 + math.log(1e-5 / REST_KE) / 2e-4
        assert fed(now).steps_left(now, 10 ** 6) == pytest.approx(at_threshold - now + CHECK)


def test_while_the_energy_rises_there_is_no_estimate_or_as_many_steps_again():
    estimate = fed(8000)                               # before the peak
    assert estimate.decay_steps() is None and estimate.steps_left(8000, 10 ** 6) is None
    assert estimate.steps_left_or_as_long_again(8000, 10 ** 6) == 8000
    assert fed(400).steps_left_or_as_long_again(400, 10 ** 6) == CHECK   # at least a check


def test_a_fall_shorter_than_a_check_after_the_peak_gives_no_estimate_yet():
    assert fed(10000 + CHECK // 2).steps_left(10500, 10 ** 6) is None
    assert fed(10000 + 2 * CHECK).steps_left(12000, 10 ** 6) is not None


def test_a_second_rise_above_the_first_peak_restarts_the_decay_from_it():
    def twice(step):                      # a column that comes down a second time at 40,000
        return decaying(step) if step < 40000 else decaying(step - 30000, peak_ke=3e-5)
    now = 50000
    at_threshold = 40000 + math.log(3e-5 / REST_KE) / 2e-4
    assert fed(now, twice).steps_left(now, 10 ** 6) == pytest.approx(at_threshold - now + CHECK)


def test_below_the_threshold_one_check_is_left_and_the_bound_caps_every_estimate():
    estimate = fed(40000)
    estimate.add(40200, 0.5 * REST_KE)
    assert estimate.steps_left(40200, 10 ** 6) == CHECK
    estimate.add(40400, 0.0)                           # every bead at rest
    assert estimate.steps_left(40400, 10 ** 6) == CHECK
    assert estimate.steps_left(40400, 40900) == 500
    assert fed(30000).steps_left(30000, 31000) == 1000
    assert fed(8000).steps_left_or_as_long_again(8000, 10000) == 2000


def test_a_new_phase_forgets_the_last_ones_peak():
    estimate = fed(30000)
    estimate.clear()
    estimate.add(30200, 1e-6)
    assert estimate.steps_left(30200, 10 ** 6) is None


def test_the_rest_check_comes_from_the_decks_variables_or_their_defaults():
    # inputs/heap_output.in: checks every 0.01 s, at rest below 6.6e-11 J per bead
    assert rest_check({"dt": "8.1e-06"}) == (math.ceil(0.01 / 8.1e-6), 6.6e-11)
    assert rest_check({"dt": "1e-05", "check_time": "0.02", "rest_ke": "1e-9"}) == (2000, 1e-9)


VARIABLES = {"dt": "1e-05", "check_time": "0.01", "rest_ke": str(REST_KE)}
AT_THRESHOLD = 10000 + math.log(1e-5 / REST_KE) / 2e-4      # the step at which decaying() is
FUNNEL_HEADER = HEADER + "           tip       heap_top       in_funne "


def pour_line(step, zmax):
    return f"{step} 1657 0 0 {decaying(step)} {zmax}"


def funnel_line(step, in_funnel):
    return f"{step} 1657 0 0 {decaying(step)} 0.01 0.03 0.01 {in_funnel}"


def test_the_lift_has_its_phases_estimate_and_the_pour_and_the_funnel_theirs():
    lift = {**VARIABLES, "lift_speed": "0.01", "cylinder_radius": "0.008",
            "target_aspect_ratio": "4", "max_settle_time": "1", "max_rest_time": "1"}
    assert isinstance(steps_estimate("lift", lift, 1, 10 ** 6), LiftEta)
    assert isinstance(steps_estimate("pour", VARIABLES, 12, 10 ** 6, {"funnel_bottom": 0.05}),
                      PourEta)
    assert isinstance(steps_estimate("funnel", VARIABLES, 12, 10 ** 6), PourEta)


def test_the_pour_has_no_estimate_while_a_bead_is_in_its_funnel_then_the_decay_from_then():
    eta = steps_estimate("pour", VARIABLES, 12, 10 ** 6, {"funnel_bottom": 0.05})
    assert eta.remaining() is None                                   # no thermo line yet
    eta.feed(HEADER)
    for step in range(0, 20001, THERMO):          # the energy falls, but beads are still
        eta.feed(pour_line(step, 0.05))           # at the funnel's bottom
        assert eta.remaining() is None
    for step in range(20200, 24001, THERMO):
        eta.feed(pour_line(step, 0.03))
    # the decay from the flow's end on (the energy of 20,200 its peak) is exponential
    assert eta.remaining() == pytest.approx(AT_THRESHOLD - 24000 + CHECK)
    eta.feed(pour_line(24200, 0.06))              # a bead thrown up later: the flow is over
    assert eta.remaining() == pytest.approx(AT_THRESHOLD - 24200 + CHECK)


def draining(step, full=100, start=4000, empty=20200):
    """Beads above the tip: `full` until `start`, then falling at a steady rate to 0 at `empty`."""
    return full if step <= start else max(0.0, full * (empty - step) / (empty - start))


def test_an_empty_funnel_rests_the_floor_after_a_short_flow_then_by_the_decay_a_jam_none():
    eta = steps_estimate("funnel", VARIABLES, 12, 10 ** 6)
    jammed = steps_estimate("funnel", VARIABLES, 12, 10 ** 6)
    eta.feed(FUNNEL_HEADER)
    jammed.feed(FUNNEL_HEADER)
    for step in range(0, 24001, THERMO):                 # empty from 20,200 on
        eta.feed(funnel_line(step, draining(step)))
        jammed.feed(funnel_line(step, max(3.0, draining(step))))  # an arch holds the last 3
    # the flow ran from the last full row (4,000) to the funnel's emptying (20,200): a share of
    # it is less than the floor, at dt = 1e-5 s
    floor = FUNNEL_REST_TIME_MIN / 1e-5
    assert FUNNEL_REST_SHARE * (20200 - 4000) < floor
    assert eta.remaining() == pytest.approx(20200 + floor - 24000)
    assert jammed.remaining() is None
    for step in range(24200, 40001, THERMO):             # past the expected rest
        eta.feed(funnel_line(step, 0))
    assert 20200 + floor < 40000
    assert eta.remaining() == pytest.approx(AT_THRESHOLD - 40000 + CHECK)


def test_a_funnel_resumed_once_empty_expects_the_floor_from_its_first_line():
    eta = steps_estimate("funnel", VARIABLES, 12, 10 ** 6)
    eta.feed(FUNNEL_HEADER)
    for step in range(30000, 31001, THERMO):
        eta.feed(funnel_line(step, 0))
    assert eta.remaining() == pytest.approx(30000 + FUNNEL_REST_TIME_MIN / 1e-5 - 31000)


def test_an_empty_funnel_rests_a_share_of_a_long_flow_after_it():
    eta = steps_estimate("funnel", VARIABLES, 12, 10 ** 6)
    eta.feed(FUNNEL_HEADER)
    for step in range(0, 100001, THERMO):                # empty from 96,200 on
        eta.feed(funnel_line(step, draining(step, empty=96200)))
    share = FUNNEL_REST_SHARE * (96200 - 4000)
    assert share > FUNNEL_REST_TIME_MIN / 1e-5
    assert eta.remaining() == pytest.approx(96200 + share - 100000)


def spurts(step):
    """3,200 beads above the tip until step 5,000, then 32 leave every 800 steps: 0.04 a step
    on the whole, the last check's rate above or below that."""
    return 3200 - 32 * max(0, math.ceil((step - 5000) / 800))


def test_while_the_funnel_drains_its_beads_left_at_the_flows_mean_rate_give_its_end():
    eta = steps_estimate("funnel", VARIABLES, 1, 10 ** 6)
    eta.feed(FUNNEL_HEADER)
    for step in range(0, 5001, THERMO):                  # the first beads reach the mouth
        eta.feed(funnel_line(step, spurts(step)))
    assert eta.remaining() is None
    for step in range(5200, 20001, THERMO):
        eta.feed(funnel_line(step, spurts(step)))
    assert spurts(20000) > (1 - FUNNEL_SHARE_BEFORE_RATE) * 3200
    assert eta.remaining() is None                       # not yet a quarter out
    for step in range(20200, 30001, THERMO):
        eta.feed(funnel_line(step, spurts(step)))
    left = spurts(30000)
    to_empty = left * (30000 - 5000) / (3200 - left)     # at the mean rate since step 5,000
    flow = 30000 + to_empty - 5000
    assert FUNNEL_REST_SHARE * flow > FUNNEL_REST_TIME_MIN / 1e-5
    assert eta.remaining() == pytest.approx(to_empty + FUNNEL_REST_SHARE * flow)
    last_checks_rate = (spurts(28800) - left) / 1200
    assert last_checks_rate != pytest.approx((3200 - left) / 25000, rel=0.1)
    assert steps_estimate("funnel", VARIABLES, 1, 30000).remaining() is None
    capped = steps_estimate("funnel", VARIABLES, 1, 30000)
    for line in [FUNNEL_HEADER] + [funnel_line(s, 3200 - 80 * s // 1000)
                                   for s in range(0, 20001, THERMO)]:
        capped.feed(line)
    assert capped.remaining() == 10000                   # the bound


def test_a_funnel_whose_count_stops_falling_for_a_check_gives_only_the_bound():
    eta = steps_estimate("funnel", VARIABLES, 1, 10 ** 6)
    eta.feed(FUNNEL_HEADER)
    for step in range(0, 30001, THERMO):
        eta.feed(funnel_line(step, spurts(step)))
    assert eta.remaining() is not None
    for step in range(30200, 31401, THERMO):             # no bead leaves for 1,200 steps
        eta.feed(funnel_line(step, spurts(30000)))
    assert eta.remaining() is None


def test_the_pours_progress_line_gives_the_bound_while_it_flows_then_the_estimate():
    stream = io.StringIO()
    progress = Progress(10 ** 6, stream=stream, every=0.0,
                        estimate=steps_estimate("pour", VARIABLES, 12, 10 ** 6,
                                                {"funnel_bottom": 0.05}))
    progress.feed(HEADER)
    for step in range(0, 20001, THERMO):
        progress.feed(pour_line(step, 0.06))
    assert "of at most 1000000 steps (step 20000, setup), ETA <= " in \
        stream.getvalue().splitlines()[-1]
    for step in range(20200, 30001, THERMO):
        progress.feed(pour_line(step, 0.02))
    assert f"of about {AT_THRESHOLD + CHECK:.0f} steps (step 30000, setup), ETA about " in \
        stream.getvalue().splitlines()[-1]
