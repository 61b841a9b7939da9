"""The run folder's inputs of a heap case: the built chains, the wall meshes and the deck's
variables."""
import math
from pathlib import Path

import numpy as np

from flexchain_tools import meshes
from flexchain_tools.chain_builder import (BUILD_PACKING, LOOSEST_GROWTH, Cylinder, bead_volume,
                                           build_chains, write_data_file)
from flexchain_tools.checkout import INPUTS
from flexchain_tools.errors import UserError
from flexchain_tools.heap_case import HeapCase, container_radius
from flexchain_tools.presets import MAX_RELAX_TIME, bead_density, bead_diameter, soft_settle


def prepare(case: HeapCase, run_dir: Path) -> dict:
    """Build the chains, write chains.data and the wall meshes; return the deck's variables."""
    p = case.preset
    d0 = bead_diameter()
    radius = container_radius(case)
    volume = case.n_chains * case.chain_length * bead_volume(d0)
    build_height = volume / (LOOSEST_GROWTH * math.pi * radius**2) + 4 * d0
    try:
        chains = build_chains(case.n_chains, case.chain_length, Cylinder(radius, build_height),
                              diameter=d0, density=bead_density(), packing=BUILD_PACKING,
                              seed=case.seed)
    except UserError as error:
        if case.protocol == "lift":
            raise UserError(f"--aspect-ratio {case.aspect_ratio:g} (a tube of radius "
                            f"{1e3 * radius:.2f} mm): {error}") from None
        raise
    tube_height = chains.fill_height + d0
    # The material settles to a bulk volume fraction of about 0.5. As a cone with a 15-degree
    # flank (flatter than any heap here) it would reach r15; the domain leaves room beyond it.
    bulk = volume / 0.5
    r15 = (3 * bulk / (math.pi * math.tan(math.radians(15)))) ** (1 / 3)
    reach = 1.5 * max(radius, r15) + 5 * d0
    variables = {"inputs": INPUTS, "settings": INPUTS / "model.settings",
                 "data_file": "chains.data", "kn": p.kn, "kt": p.kn, "dt": p.dt, "mu": case.mu,
                 "dump_time": p.dump_time, "restart_time": p.dump_time,
                 "catch_radius": reach - d0}     # beads thrown outward stay in the domain
    if case.protocol == "lift":
        # The tube moves in the lift, where every triangle is moved and tested at every step:
        # rings up to 8 facet widths tall (smallest angle 7.1 deg, above the deck's curvature
        # of 6 deg) make the same facets from a third of the triangles of the default aspect.
        tube = meshes.frustum(radius, radius, 0.0, tube_height, aspect=8.0)
        meshes.write_stl(run_dir / "cylinder.stl", tube, "cylinder")
        # The lift loads, segment by segment, only the rings of the tube that a bead can reach.
        ring_height = float(np.diff(np.unique(tube[..., 2])).max())
        settle = soft_settle(p)
        variables.update(cylinder_mesh="cylinder.stl", cylinder_radius=radius,
                         target_aspect_ratio=case.aspect_ratio,
                         tube_ring=ring_height, lift_speed=p.lift_speed,
                         settle_kn=settle.kn, settle_dt=settle.dt,
                         max_settle_time=p.max_settle_time, max_relax_time=MAX_RELAX_TIME,
                         max_rest_time=p.max_rest_time)
        z_range = (-0.005, 2 * tube_height + 2 * d0)
        max_steps = (p.max_settle_time / settle.dt
                     + (MAX_RELAX_TIME + tube_height / p.lift_speed + p.max_rest_time) / p.dt)
    else:
        # A hopper tube above a 60-degree funnel whose orifice (radius 0.75 R) lets chains
        # flow: an orifice of radius 0.4 R (R = 9 mm) jammed chains of 12 beads; the disk has
        # twice the hopper's radius.
        orifice = 0.75 * radius
        # The orifice must clear the heap: a cone of the bulk volume with a 60-degree flank
        # (steeper than any heap here) is this high.
        r60 = (3 * bulk / (math.pi * math.tan(math.radians(60)))) ** (1 / 3)
        funnel_bottom = r60 * math.tan(math.radians(60)) + 4 * d0
        funnel_top = funnel_bottom + (radius - orifice) * math.tan(math.radians(60))
        chains.positions[..., 2] += funnel_top
        hopper_top = funnel_top + tube_height
        meshes.write_stl(run_dir / "hopper.stl",
                         meshes.frustum(radius, radius, funnel_top, hopper_top), "hopper")
        meshes.write_stl(run_dir / "funnel.stl",
                         meshes.frustum(orifice, radius, funnel_bottom, funnel_top), "funnel")
        meshes.write_stl(run_dir / "disk.stl", meshes.disk(2.0 * radius, 0.0), "disk")
        catch_z = -4 * d0
        variables.update(hopper_mesh="hopper.stl", funnel_mesh="funnel.stl",
                         disk_mesh="disk.stl", catch_z=catch_z,
                         max_pour_time=p.max_settle_time + p.max_rest_time + 0.5)
        z_range = (catch_z - d0, hopper_top + 2 * d0)
        max_steps = (p.max_settle_time + p.max_rest_time + 0.5) / p.dt
    domain = [[-reach, reach], [-reach, reach], list(z_range)]
    write_data_file(chains, run_dir / "chains.data", domain=domain)
    return {"variables": {k: str(v) for k, v in variables.items()},
            "max_steps": int(max_steps), "n_beads": chains.n_beads,
            "fill_packing": round(chains.packing, 4)}   # the builder's loose fill

