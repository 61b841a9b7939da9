"""The processor grid of a heap run, for the whole run or per phase of the lift (`heap
--processors`): which bricks LIGGGHTS splits the box into (its `processors` command), as the
heap decks' variables px, py, pz and, for the lift, lift_px ... and rest_px ... (inputs/in.heap_lift
starts each phase that has a grid of its own again from the restart of the phase before).

LIGGGHTS 3.8 has no balance command: a rank owns the beads in its brick, so a tall column wants
another grid than the cone it collapses into (docs/cluster.md)."""
import math
import re

from flexchain_tools.core.errors import UserError

# The lift's phases that can have a grid of their own, and the prefix of their deck variables:
# the settle's grid is the run's start grid (px, py, pz), written without a phase.
LIFT_PHASES = {"settle": "", "lift": "lift_", "rest": "rest_"}
GRID = re.compile(r"^(\d+)x(\d+)x(\d+)$")


def parse_processors(texts, protocol: str, nprocs: int) -> dict:
    """{phase: (px, py, pz)} of --processors values: `PXxPYxPZ` for the run's start (phase "":
    the whole run, or the lift's settle) and, for the lift, `PHASE=PXxPYxPZ` with PHASE one of
    LIFT_PHASES. Every grid must have nprocs bricks. Empty if none given (LIGGGHTS then chooses
    px x py x 1)."""
    grids = {}
    for text in texts or ():
        phase, _, grid = text.rpartition("=")
        match = GRID.match(grid)
        sizes = tuple(int(n) for n in match.groups()) if match else ()
        if not sizes or 0 in sizes:
            raise UserError(f"--processors takes grids PXxPYxPZ of whole numbers >= 1, "
                            f"optionally after PHASE=, got {text!r}")
        if phase and protocol != "lift":
            raise UserError(f"--processors {text}: only the lift has phases of their own "
                            f"(settle, lift, rest); give the {protocol} one grid PXxPYxPZ")
        if phase and phase not in LIFT_PHASES:
            raise UserError(f"--processors {text}: the lift's phases are "
                            f"{', '.join(LIFT_PHASES)}, not {phase!r}")
        if math.prod(sizes) != nprocs:
            raise UserError(f"--processors {text}: {grid} is {math.prod(sizes)} bricks, but the "
                            f"run has --np {nprocs} rank(s); each grid needs one brick per rank")
        phase = "" if phase == "settle" else phase
        if phase in grids:
            raise UserError(f"--processors gives the {phase or 'start'} two grids")
        grids[phase] = sizes
    return grids


def deck_variables(grids: dict, protocol: str) -> dict:
    """The deck variables of the grids: px, py, pz of the start (the whole run's), and
    lift_px ... and rest_px ... of the lift's phases that have a grid of their own. A lift
    split in z in any phase gets zboundary s: its box then follows the beads in z
    (inputs/heap_start.in), so that the slices divide the column, not the box above it."""
    variables = {}
    for phase, sizes in grids.items():
        prefix = LIFT_PHASES[phase] if phase else ""
        variables.update({f"{prefix}p{axis}": n for axis, n in zip("xyz", sizes)})
    if protocol == "lift" and any(sizes[2] > 1 for sizes in grids.values()):
        variables["zboundary"] = "s"
    return variables


def processors_options(grids: dict) -> list:
    """The --processors options that give `grids` back (parse_processors)."""
    if not grids:
        return []
    return ["--processors", *((f"{phase}=" if phase else "") + "x".join(map(str, sizes))
                              for phase, sizes in grids.items())]
