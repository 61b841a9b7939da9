"""The lift's ETA estimate (running/lift_eta.py): each phase's rule from synthetic screen lines,
with the steps worked out here from the schedule (the decay to rest: tests/test_rest_eta.py)."""
import io
import json
import math
import re
import subprocess
import sys
from dataclasses import replace

import pytest

from flexchain_tools.core.checkout import REPO_ROOT
from flexchain_tools.measure.run_folder import RunFolder
from flexchain_tools.running.deck_runner import Progress
from flexchain_tools.running.lift_eta import LiftEta, LiftSchedule, lift_schedule
from flexchain_tools.running.run_log import thermo_tables

SCHEDULE = LiftSchedule(dt=1e-5, lift_speed=0.01, bead_diameter=0.002, tube_radius=0.008,
                        column_height=0.064, max_settle_steps=60000, check_steps=1000,
                        max_rest_steps=150000, rest_ke=1e-10, angle_deg=35.0)
# inputs/heap_output.in's thermo_style custom step atoms c_ke c_erot v_ke_per_bead c_zmax, as
# LIGGGHTS prints its header (IDs without their prefix, cut to 8 characters)
HEADER = "    Step    Atoms             ke           erot       ke_per_b           zmax "
PER_STEP = SCHEDULE.lift_speed * SCHEDULE.dt          # the tube's rise per step, m


def thermo(step, ke, zmax):
    return f"{step} 1657 0 0 {ke} {zmax}"


def cone(height):
    tan = math.tan(math.radians(35.0))
    return (3 * 0.008 ** 2 * height * tan ** 2) ** (1 / 3)


def fed(*lines):
    eta = LiftEta(SCHEDULE)
    for line in lines:
        eta.feed(line)
    return eta


def test_the_settle_takes_as_long_again_within_its_bound():
    lift = (cone(0.064) + 0.004) / PER_STEP
    eta = fed("flexchain: settle at most 60 checks of 1000 steps", HEADER,
              thermo(5000, 1e-6, 0.2))
    assert eta.remaining() == pytest.approx(5000 + lift + 1000)
    eta.feed(thermo(40000, 1e-6, 0.1))          # as long again would pass the bound
    assert eta.remaining() == pytest.approx(20000 + lift + 1000)
    eta.feed(thermo(41000, 1e-11, 0.07))         # at rest: one check
    assert eta.remaining() == pytest.approx(1000 + lift + 1000)


def test_the_lift_ends_at_the_expected_cone_then_at_the_highest_bead():
    eta = fed("flexchain: settled column height 0.066 m, aspect ratio H/D 4.1 (target 4)",
              "flexchain: lift by 0.068 m in 680000 steps", HEADER, thermo(0, 1e-9, 0.066))
    end = cone(0.066) + 0.004
    assert cone(0.066) == pytest.approx(0.0185, abs=5e-4)     # the settled height counts
    assert eta.remaining() == pytest.approx(end / PER_STEP + 1000)
    # 10 mm up, the highest bead below the cone's height: it is the end height
    eta.feed(thermo(100000, 1e-9, 0.012))
    assert eta.remaining() == pytest.approx((0.016 - 0.010) / PER_STEP + 1000)
    # 25 mm up, past the cone's height, and a column still 40 mm high: its top is followed
    eta.feed(thermo(250000, 1e-9, 0.040))
    assert eta.remaining() == pytest.approx((0.044 - 0.025) / PER_STEP + 1000)
    eta.feed(thermo(450000, 1e-9, 0.040))        # past the end: only the rest is left
    assert eta.remaining() == pytest.approx(1000)


@pytest.mark.parametrize("aspect_ratio, speed, rise_mm, within", [
    (9.8, 0.04, 66, 0.03), (19.1, 0.02, 66, 0.03), (38.2, 0.02, 77, 0.03), (93.3, 0.02, 110, 0.03),
    # 5 mm/s, the mean over seeds 1-3, 1-2 at H/D 16 (docs/validation/lab-transition-D16)
    (1.03, 0.005, 16.0, 0.1), (2.0, 0.005, 22.7, 0.1), (3.93, 0.005, 34.0, 0.1),
    (7.8, 0.005, 46.0, 0.1), (15.5, 0.005, 59.0, 0.1)])
def test_a_column_of_chains_gives_way_where_the_recorded_lifts_did(aspect_ratio, speed, rise_mm,
                                                                   within):
    # the tube's rise at the end of the lifts of M = 12 in the 16 mm tube (docs/heaps.md)
    chains = replace(SCHEDULE, chain_length=12, lift_speed=speed)
    rise = chains.standing_rise(aspect_ratio * 0.016)
    assert rise == pytest.approx(rise_mm * 1e-3, rel=within)


def test_a_slow_lift_expects_the_foot_to_give_way_at_sqrt_h_d():
    chains = replace(SCHEDULE, chain_length=12, lift_speed=0.005)
    assert chains.standing_rise(0.064) == pytest.approx(math.sqrt(0.064 * 0.016))
    # twice as fast: 2^0.13 higher, until the line of the fast lifts is lower
    faster = replace(chains, lift_speed=0.01)
    assert faster.standing_rise(0.064) == pytest.approx(math.sqrt(0.064 * 0.016) * 2 ** 0.13)
    assert faster.standing_rise(0.64) == pytest.approx((3.24 + 0.039 * 40) * 0.016)


def test_a_column_of_chains_is_expected_to_stand_until_the_tube_is_4_1_diameters_up():
    chains = replace(SCHEDULE, chain_length=12, column_height=0.32)
    standing = 4.1 * 0.016                       # the tube's rise when the foot gives way
    assert standing > cone(0.32) + 0.004          # above the cone's end
    eta = LiftEta(chains)
    for line in ("flexchain: lift by 0.324 m in 3240000 steps", HEADER, thermo(0, 1e-9, 0.32)):
        eta.feed(line)
    assert eta.remaining() == pytest.approx(standing / PER_STEP + 1000)
    # 70 mm up and the column still stands: its top is followed
    eta.feed(thermo(700000, 1e-9, 0.30))
    assert eta.remaining() == pytest.approx((0.304 - 0.070) / PER_STEP + 1000)
    # a short column gives way sooner, at the slow lift's sqrt(H D) (times 2^0.13 at 10 mm/s)
    short = LiftEta(replace(SCHEDULE, chain_length=12, column_height=0.032))
    short.feed("flexchain: lift by 0.034 m in 340000 steps")
    slow_rise = math.sqrt(0.032 * 0.016) * 2 ** 0.13
    assert cone(0.032) + 0.004 < slow_rise < 0.032 + 0.004
    assert short.remaining() == pytest.approx(slow_rise / PER_STEP + 1000)
    # a column lower than that is expected to stand until the tube has passed its top
    shortest = LiftEta(replace(SCHEDULE, chain_length=12, column_height=0.008))
    shortest.feed("flexchain: lift by 0.010 m in 100000 steps")
    assert shortest.remaining() == pytest.approx((0.008 + 0.004) / PER_STEP + 1000)
    # single beads: the cone's end, whatever the column's height
    beads = LiftEta(replace(SCHEDULE, column_height=0.32))
    beads.feed("flexchain: lift by 0.324 m in 3240000 steps")
    assert beads.remaining() == pytest.approx((cone(0.32) + 0.004) / PER_STEP + 1000)


def test_the_rest_takes_as_long_again_while_its_energy_does_not_fall_within_its_bound():
    eta = fed("flexchain: lift by 0.068 m in 680000 steps", HEADER, thermo(300000, 1e-6, 0.02),
              "flexchain: rest at most 150 checks of 1000 steps")
    eta.feed(thermo(330000, 1e-6, 0.02))
    assert eta.remaining() == 30000
    eta.feed(thermo(400000, 1e-6, 0.02))
    assert eta.remaining() == 50000               # the bound: 150,000 steps of rest
    eta.feed(thermo(401000, 1e-11, 0.02))
    assert eta.remaining() == 1000


def test_a_falling_energy_in_the_rest_is_extrapolated_from_the_rests_own_peak():
    eta = fed("flexchain: lift by 0.068 m in 680000 steps", HEADER, thermo(300000, 1e-3, 0.02),
              "flexchain: rest at most 150 checks of 1000 steps")
    # from 1e-6 J at the rest's start, e-fold every 5,000 steps (the lift's 1e-3 is forgotten)
    for step in range(300000, 320001, 500):
        eta.feed(thermo(step, 1e-6 * math.exp(-(step - 300000) / 5000), 0.02))
    at_threshold = 300000 + 5000 * math.log(1e-6 / SCHEDULE.rest_ke)
    assert eta.remaining() == pytest.approx(at_threshold - 320000 + 1000)


def test_the_schedule_comes_from_the_decks_variables():
    variables = {"dt": "8.1e-06", "settle_dt": "8.1e-06", "lift_speed": "0.005",
                 "cylinder_radius": "0.008", "target_aspect_ratio": "4.0",
                 "max_settle_time": "0.6", "max_rest_time": "1.5",
                 "inputs": "/somewhere/inputs", "data_file": "chains.data"}
    schedule = lift_schedule(variables)
    assert schedule.column_height == pytest.approx(0.064)
    assert schedule.max_settle_steps == math.ceil(0.6 / 8.1e-6)
    # inputs/heap_output.in: checks every 0.01 s, at rest below 6.6e-11 J per bead
    assert schedule.check_steps == math.ceil(0.01 / 8.1e-6) and schedule.rest_ke == 6.6e-11
    # single beads are calibrated against the lab's 33 deg: their heap is expected at it
    assert schedule.angle_deg == 33.0
    # chains were calibrated on the funnel: their lifted columns are expected at 35 deg
    assert lift_schedule(variables, chain_length=12).angle_deg == 35.0


def test_the_progress_line_gives_the_estimate_and_the_bound():
    stream = io.StringIO()
    progress = Progress(3000000, stream=stream, every=0.0, estimate=LiftEta(SCHEDULE))
    for line in ["flexchain: lift by 0.068 m in 680000 steps", HEADER,
                 thermo(0, 1e-9, 0.066), thermo(100000, 1e-9, 0.066)]:
        progress.feed(line)
    last = stream.getvalue().splitlines()[-1]
    left = (cone(0.064) + 0.004 - 100000 * PER_STEP) / PER_STEP + 1000
    assert f"of about {100000 + left:.0f} steps (step 100000, lift), ETA about " in last
    assert "(at most " in last


def test_the_accuracy_benchmark_replays_a_real_lift(quick_run):
    """benchmarks/eta_accuracy.py on the quick lift: the log's steps, and an estimate at each
    share of the run."""
    result = subprocess.run([sys.executable, str(REPO_ROOT / "benchmarks" / "eta_accuracy.py"),
                             str(quick_run)], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    summary = json.loads((quick_run / "summary.json").read_text())
    row = result.stdout.splitlines()[-1].split()
    assert row[0].endswith(quick_run.name) and row[1] == summary["outputs"]["regime"]
    assert int(row[3]) == summary["timings"]["steps"]
    assert len(row) == 4 + 5 and all(re.fullmatch(r"-?\d+", value) for value in row[4:])


def test_the_accuracy_benchmark_replays_a_real_lift_in_time(quick_run):
    """eta_accuracy.py --time: the run's loop time is the sum of its log's `Loop time` lines, and
    there is a figure at each share of it."""
    result = subprocess.run([sys.executable, str(REPO_ROOT / "benchmarks" / "eta_accuracy.py"),
                             "--time", str(quick_run)], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stderr
    loops = [float(t) for t in re.findall(r"^Loop time of (\S+) on",
                                          (quick_run / "log.liggghts").read_text(), re.MULTILINE)]
    row = result.stdout.splitlines()[-1].split()
    assert row[0].endswith(quick_run.name) and int(row[3]) == round(sum(loops))
    assert len(row) == 4 + 5 and all(re.fullmatch(r"-?\d+", value) for value in row[4:])


def test_the_estimate_follows_the_highest_bead_and_the_energy_of_a_real_log(quick_run):
    """The thermo columns are found by the names that LIGGGHTS prints: fed the quick lift's log,
    the estimate holds its last row's highest bead and kinetic energy per bead."""
    eta = LiftEta(lift_schedule(RunFolder.open(quick_run).variables, 12))
    log = (quick_run / "log.liggghts").read_text()
    for line in log.splitlines():
        eta.feed(line)
    last = thermo_tables(log)[-1].iloc[-1]
    assert eta.zmax == last["zmax"] and eta.ke == last["ke_per_b"]
