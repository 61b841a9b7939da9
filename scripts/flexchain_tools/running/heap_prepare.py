"""The run folder's inputs of a heap case: the built chains, the wall meshes and the deck's
variables."""
import math
from dataclasses import asdict
from pathlib import Path

from flexchain_tools.core.checkout import INPUTS
from flexchain_tools.core.errors import UserError
from flexchain_tools.model import meshes
from flexchain_tools.model.chain_builder import (BUILD_PACKING, LOOSEST_GROWTH, Cylinder,
                                                 bead_volume, build_chains, write_data_file)
from flexchain_tools.model.heap_case import (BULK_PACKING, FUNNEL_MOUTH_DIAMETER,
                                             FUNNEL_RISE_ACCELERATION, FUNNEL_RISE_STEP, FUNNEL_TIME_MARGIN,
                                             FUNNEL_TIP_GAP, FUNNEL_TOP_SPEED, FunnelGeometry,
                                             HeapCase, PourGeometry, beverloo_discharge_time,
                                             cone_radius, container_radius)
from flexchain_tools.model.presets import (MAX_RELAX_TIME, bead_density, bead_diameter, gravity,
                                           soft_settle)
from flexchain_tools.model.rough_base import rough_base


def prepare(case: HeapCase, run_dir: Path) -> dict:
    """Build the chains, write chains.data and the wall meshes; return the deck's variables."""
    p = case.preset
    d0 = bead_diameter()
    radius = container_radius(case)
    volume = case.n_chains * case.chain_length * bead_volume(d0)
    build_height = volume / (LOOSEST_GROWTH * math.pi * radius**2) + 4 * d0
    portions = 1 if case.feed_chains is None else math.ceil(case.n_chains / case.feed_chains)
    if portions > 1:        # each slab is at least 3 d0 high (chain_builder)
        build_height += portions * 4 * d0
    try:
        chains = build_chains(case.n_chains, case.chain_length, Cylinder(radius, build_height),
                              diameter=d0, density=bead_density(), packing=BUILD_PACKING,
                              seed=case.seed, slab_chains=case.feed_chains)
    except UserError as error:
        if case.protocol == "lift":
            raise UserError(f"--aspect-ratio {case.aspect_ratio:g} (a tube of radius "
                            f"{1e3 * radius:.2f} mm): {error}") from None
        raise
    tube_height = chains.fill_height + d0
    fixed_beads, geometry = None, {"tube_radius": radius}
    # As a cone with a 15-degree flank (flatter than any heap here) the material would reach
    # r15; the domain leaves room beyond it.
    r15 = cone_radius(volume / BULK_PACKING, 15.0)
    reach = 1.5 * max(radius, r15) + 5 * d0
    variables = {"inputs": INPUTS, "settings": INPUTS / "model.settings",
                 "data_file": "chains.data", "kn": p.kn, "kt": p.kn, "dt": p.dt, "mu": case.mu,
                 "dump_time": p.dump_time, "restart_time": p.restart_time}
    if case.protocol == "lift":
        # The tube is a primitive wall of the deck (zcylinder, then zcylinder/edge for the lift):
        # no mesh.
        settle = soft_settle(p)
        max_settle_time = settle_time_bound(p.max_settle_time, chains.fill_height,
                                            2 * radius * case.aspect_ratio)
        variables.update(cylinder_radius=radius, target_aspect_ratio=case.aspect_ratio,
                         lift_speed=p.lift_speed,
                         settle_kn=settle.kn, settle_dt=settle.dt,
                         max_settle_time=max_settle_time, max_relax_time=MAX_RELAX_TIME,
                         max_rest_time=p.max_rest_time)
        # The tube is no part of the domain: the box's top need only clear the fill, with room
        # for a bead thrown up as the fill falls (the deck's box follows a bead that the tube
        # carries higher: boundary f f m in inputs/heap_start.in).
        z_range = (-0.005, 1.1 * tube_height + 2 * d0)
        max_steps = (max_settle_time / settle.dt
                     + (MAX_RELAX_TIME + tube_height / p.lift_speed + p.max_rest_time) / p.dt)
    elif case.protocol == "funnel":
        funnel = FunnelGeometry.of(case)
        # The hopper and funnel rise in segments, in which every triangle is moved and tested
        # at every step: rings up to 8 facet widths tall (smallest angle 7.1 deg, above the
        # deck's curvature of 4 deg), the same facets from a third of the triangles.
        hopper_top = _hopper_and_funnel(run_dir, chains, radius, funnel.mouth_radius,
                                        funnel.tip_z, funnel.funnel_top, tube_height, aspect=8.0)
        # The time limit: the pour's, and FUNNEL_TIME_MARGIN times the discharge time of free
        # beads through the mouth. An arch that stops the flow ends the run sooner, at rest.
        # A fed funnel adds, per portion, twice its fall from the hopper's bottom to the tip.
        fall = math.sqrt(2 * (funnel.funnel_top - funnel.tip_z) / gravity())
        max_time = (p.max_settle_time + p.max_rest_time + 0.5 + FUNNEL_TIME_MARGIN
                    * beverloo_discharge_time(case.n_beads, FUNNEL_MOUTH_DIAMETER)
                    + (2 * portions * fall if portions > 1 else 0.0))
        if case.feed_chains is not None:
            _hold_above_hopper(chains, case.feed_chains, funnel.max_rise + d0)
            variables.update(feed_chains=case.feed_chains, feed_threshold=case.feed_beads / 2,
                             chain_length=case.chain_length, funnel_top=funnel.funnel_top)
        variables.update(hopper_mesh="hopper.stl", funnel_mesh="funnel.stl",
                         tip_z=funnel.tip_z, tip_gap=FUNNEL_TIP_GAP, rise_step=FUNNEL_RISE_STEP,
                         rise_accel=FUNNEL_RISE_ACCELERATION, top_speed=FUNNEL_TOP_SPEED,
                         max_rise=funnel.max_rise, max_funnel_time=max_time)
        z_range = (-0.005, hopper_top + funnel.max_rise + 2 * d0)
        # A rise of D >= FUNNEL_RISE_STEP takes 2 sqrt(D / a) <= 2 D / sqrt(FUNNEL_RISE_STEP a).
        rises = 2 * funnel.max_rise / math.sqrt(FUNNEL_RISE_STEP * FUNNEL_RISE_ACCELERATION)
        max_steps = (max_time + rises) / p.dt
        geometry = asdict(funnel)
    else:
        pour = PourGeometry.of(case)
        hopper_top = _hopper_and_funnel(run_dir, chains, radius, pour.orifice_radius,
                                        pour.funnel_bottom, pour.funnel_top, tube_height)
        meshes.write_stl(run_dir / "disk.stl", meshes.disk(pour.base_radius, 0.0), "disk")
        if case.base == "rough":
            fixed_beads = rough_base(pour.base_radius, d0, seed=case.seed)
        reach = max(reach, pour.base_radius + 6 * d0)
        catch_z = -4 * d0
        variables.update(hopper_mesh="hopper.stl", funnel_mesh="funnel.stl",
                         disk_mesh="disk.stl", catch_z=catch_z,
                         max_pour_time=p.max_settle_time + p.max_rest_time + 0.5)
        z_range = (catch_z - d0, hopper_top + 2 * d0)
        max_steps = (p.max_settle_time + p.max_rest_time + 0.5) / p.dt
        geometry = asdict(pour)
    variables["catch_radius"] = reach - d0      # beads thrown outward stay in the domain
    domain = [[-reach, reach], [-reach, reach], list(z_range)]
    write_data_file(chains, run_dir / "chains.data", domain=domain, fixed_beads=fixed_beads)
    return {"variables": {k: str(v) for k, v in variables.items()},
            "max_steps": int(max_steps), "n_beads": chains.n_beads,
            "n_base_beads": 0 if fixed_beads is None else len(fixed_beads),
            "geometry": geometry,
            "fill_packing": round(chains.packing, 4)}   # the builder's loose fill


def _hold_above_hopper(chains, first_portion: int, lift: float):
    """Lift every chain after the first `first_portion` (the fed funnel's slabs not poured
    at the start) by `lift` (m): above what the rising funnel can reach, so that they wait clear
    of it until inputs/funnel_feed.in pours them."""
    chains.positions[first_portion:, :, 2] += lift


def settle_time_bound(rest_time, fill_height, column_height) -> float:
    """The lift's settle bound (s): the preset's `rest_time` after the fall of the loose fill's
    top (`fill_height`, m) onto the settled column's (`column_height`, m), sqrt(2 h / g). The
    builder's fill of a tall column is about three times the column's height, and its top falls
    freely: at H/D 40 in the 16 mm tube 1.2 m in 0.5 s, most of a 0.6 s bound."""
    fall = max(fill_height - column_height, 0.0)
    return rest_time + math.sqrt(2 * fall / gravity())


def _hopper_and_funnel(run_dir: Path, chains, radius, mouth_radius, mouth_z, funnel_top,
                       tube_height, aspect=3.0) -> float:
    """The hopper tube of `radius` above a funnel from `funnel_top` down to its mouth at
    `mouth_z` (hopper.stl, funnel.stl), with the chains moved up into the hopper; returns the
    hopper's top."""
    chains.positions[..., 2] += funnel_top
    hopper_top = funnel_top + tube_height
    meshes.write_stl(run_dir / "hopper.stl",
                     meshes.frustum(radius, radius, funnel_top, hopper_top, aspect=aspect),
                     "hopper")
    meshes.write_stl(run_dir / "funnel.stl",
                     meshes.frustum(mouth_radius, radius, mouth_z, funnel_top, aspect=aspect),
                     "funnel")
    return hopper_top
