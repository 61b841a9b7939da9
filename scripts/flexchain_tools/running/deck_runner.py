"""Running a heap deck under mpirun: progress from its screen output, the restarts a run can
resume from, the check that a restart is readable and the loop state that goes with it."""
import contextvars
import math
import re
import subprocess
import sys
import time
from pathlib import Path
from typing import Optional

from flexchain_tools.core.checkout import INPUTS
from flexchain_tools.model.heap_case import HeapCase
from flexchain_tools.running.liggghts import liggghts_command
from flexchain_tools.running.lift_eta import LiftEta, lift_schedule
from flexchain_tools.running.rest_eta import FunnelEta, pour_eta
from flexchain_tools.running.run_log import failure

RESTART_CHECK_TIMEOUT = 120.0   # s for serial LIGGGHTS to read a restart (it takes about 1 s)
# The run that the progress lines of this thread are about, when several run at once
# (heap_runners.LocalRunner sets it); empty for a single run.
RUN_LABEL = contextvars.ContextVar("run_label", default="")


class Progress:
    """Reads LIGGGHTS's screen output and prints the share of steps done and an ETA.

    Phases end as soon as the material is at rest, so the deck's step limit is the largest
    possible number of steps and the ETA from it an upper bound. With `estimate` (steps_estimate,
    fed the same lines) the line also gives the estimated time left and the share done
    of the estimated total."""

    def __init__(self, max_steps, stream=sys.stderr, every=5.0, label="", estimate=None):
        self.max_steps = max(1, int(max_steps))
        self.estimate = estimate
        self.prefix = f"flexchain heap {label}" if label else "flexchain heap"
        self.stream = stream
        self.every = every
        self.start = time.monotonic()
        self.first_step = None
        self.last_step = None
        self.offset = 0          # steps before the deck last reset its step counter
        self.last_print = -math.inf
        self.phase = "setup"

    def feed(self, line):
        if self.estimate is not None:
            self.estimate.feed(line)
        message = re.match(r"flexchain: (\w+)", line)
        if message:
            self.phase = message.group(1)
            return
        fields = line.split()
        if len(fields) >= 5 and fields[0].isdigit() and fields[1].isdigit():
            self.report(int(fields[0]))

    def report(self, step):
        # The lift deck restarts the step count at 0 when the experiment starts, after the settle.
        if self.last_step is not None and step < self.last_step:
            self.offset += self.last_step
        self.last_step = step
        step += self.offset
        if self.first_step is None:
            self.first_step = step
        now = time.monotonic()
        if now - self.last_print < self.every:
            return
        self.last_print = now
        done = step - self.first_step
        per_step = (now - self.start) / done if done > 0 else None
        bound = _duration(per_step * max(0, self.max_steps - step)) if per_step else "?"
        left = self.estimate.remaining() if self.estimate is not None else None
        if left is None:
            share = 100.0 * min(1.0, step / self.max_steps)
            print(f"{self.prefix}: {share:5.1f}% of at most {self.max_steps} steps "
                  f"(step {step}, {self.phase}), ETA <= {bound}", file=self.stream, flush=True)
            return
        share = 100.0 * step / (step + left) if step + left > 0 else 100.0
        eta = _duration(per_step * left) if per_step else "?"
        print(f"{self.prefix}: {share:5.1f}% of about {step + left:.0f} steps "
              f"(step {step}, {self.phase}), ETA about {eta} (at most {bound})",
              file=self.stream, flush=True)


def _duration(seconds):
    seconds = int(round(seconds))
    return f"{seconds // 60}m{seconds % 60:02d}s" if seconds >= 60 else f"{seconds}s"


def resume_points(run_dir: Path, protocol: str) -> list:
    """Where a resumed run may start, best first: (start_phase, restart file) pairs.

    Each phase writes two alternating periodic restarts, so that one survives an interruption
    during a write (each continues with its loop_state); a phase boundary writes its own
    restart. The pour and the funnel have one phase each."""
    restart = run_dir / "restart"

    def newest_first(names):
        files = [restart / name for name in names if (restart / name).is_file()]
        return sorted(files, key=lambda f: f.stat().st_mtime, reverse=True)

    if protocol in ("pour", "funnel"):
        return [(1, f) for f in newest_first([f"{protocol}.a.restart",
                                              f"{protocol}.b.restart"])]
    points = [(3, f) for f in newest_first(["rest.a.restart", "rest.b.restart",
                                            "lifted.restart"])]
    points += [(2, f) for f in newest_first(["lift.a.restart", "lift.b.restart"])]
    points += [(2, f) for f in newest_first(["settled.restart"])]
    # A restart of the relaxation (1b) continues 1b: its loop state tells the deck
    # (relax_checks_done > 0).
    points += [(1, f) for f in newest_first(["relax.a.restart", "relax.b.restart",
                                            "settle.a.restart", "settle.b.restart"])]
    return points


def steps_estimate(protocol: str, variables: dict, chain_length: int, max_steps: int,
                   geometry: Optional[dict] = None):
    """The estimate of the steps a run has left, for its progress line: the lift's phases
    (LiftEta), or the pour's and the funnel's one phase until rest (rest_eta.PourEta and
    FunnelEta; the pour's needs its prepared geometry's funnel_bottom)."""
    if protocol == "lift":
        return LiftEta(lift_schedule(variables, chain_length))
    if protocol == "funnel":
        return FunnelEta(variables, max_steps)
    return pour_eta(variables, max_steps, geometry["funnel_bottom"])


def deck_of(case: HeapCase) -> Path:
    """The deck that forms the case's heap: inputs/in.heap_<protocol>."""
    return INPUTS / f"in.heap_{case.protocol}"


def run_deck(case: HeapCase, run_dir: Path, variables: dict, nprocs: int, log_name: str,
             max_steps: int, geometry: Optional[dict] = None):
    """Run the case's deck once; returns (True, screen output) or (False, the error line).
    `geometry` is the prepared one (case.json), for the progress line's estimate."""
    command = liggghts_command(deck_of(case), nprocs, variables, log_file=log_name)
    progress = Progress(max_steps, label=RUN_LABEL.get(),
                        estimate=steps_estimate(case.protocol, variables, case.chain_length,
                                                max_steps, geometry))
    output = []
    with subprocess.Popen(command, cwd=run_dir, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                          stdin=subprocess.DEVNULL, encoding="utf-8", errors="replace",
                          bufsize=1) as process:
        for line in process.stdout:
            output.append(line)
            progress.feed(line)
    text = "".join(output)
    if process.returncode == 0 and "flexchain: finished" in text:
        return True, text
    return False, (failure(text, process.returncode, "LIGGGHTS")
                   or "LIGGGHTS ended without printing 'flexchain: finished'")


def liggghts_version(log_text: str) -> str:
    match = re.search(r"^LIGGGHTS \(Version (.*?)\)", log_text, re.MULTILINE)
    return match.group(1) if match else "unknown"


def next_log_name(run_dir: Path) -> str:
    k = 1
    while (run_dir / f"log.resume{k}.liggghts").exists():
        k += 1
    return f"log.resume{k}.liggghts"



def restart_step(run_dir: Path, restart: Path) -> Optional[int]:
    """The step of `restart` if serial LIGGGHTS reads it (inputs/check_restart.in), else None.
    The decks write every restart under a temporary name first, so a damaged one was damaged
    afterwards; LIGGGHTS may stop, crash or hang on it, hence the timeout (reading one takes
    about a second)."""
    command = liggghts_command(INPUTS / "check_restart.in", 1,
                               {"restart_in": restart.relative_to(run_dir)}, log_file="none")
    try:
        result = subprocess.run(command, cwd=run_dir, capture_output=True, encoding="utf-8",
                                errors="replace", stdin=subprocess.DEVNULL,
                                timeout=RESTART_CHECK_TIMEOUT)
    except subprocess.TimeoutExpired:
        return None
    readable = re.search(r"^flexchain: restart readable at step (\d+)$", result.stdout,
                         re.MULTILINE)
    return int(readable.group(1)) if result.returncode == 0 and readable else None


# The lines of loop state beside a phase's periodic restart (inputs/periodic_restart.in): the
# lift's chunks (in.heap_lift), and the rest checks of every other phase (run_until_rest.in).
LOOP_STATE = {"lift": ("steps_done", "steps_total")}
REST_CHECK_STATE = ("checks_done", "rest_prev")


def loop_state(restart: Path, step: int) -> Optional[dict]:
    """The deck variables that continue the phase's loop of a periodic restart (written at
    `step`) where it stopped, each line of its state as ${phase}_<name>: {} for a phase
    boundary's restart, None when the state beside the restart is missing, incomplete or of
    another step (a write interrupted between the two files)."""
    periodic = re.fullmatch(r"(\w+)\.[ab]\.restart", restart.name)
    if not periodic:
        return {}
    try:
        state = dict(line.split() for line in restart.with_suffix(".state").read_text()
                     .splitlines())
    except (OSError, ValueError):
        return None
    phase = periodic.group(1)
    names = LOOP_STATE.get(phase, REST_CHECK_STATE)
    if state.get("step") != str(step) or not set(names) <= state.keys():
        return None
    return {f"{phase}_{name}": state[name] for name in names}

