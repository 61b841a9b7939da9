"""ParaView files of a run folder: the chains as VTK PolyData, one .vtp per dumped step, and a
.pvd collection that ParaView opens as one animated dataset.

A .vtp holds the beads as points (point data: id, radius, velocity, mol, type) and the links as
lines between them (cell data: gap, tension, taut). Written with vtk's XML writer, each file
whole or not at all. Recipe: docs/paraview.md.
"""
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np
import vtk
from vtk.util.numpy_support import numpy_to_vtk, numpy_to_vtkIdTypeArray

from flexchain_tools.core.atomic import atomic_path, write_text_atomic
from flexchain_tools.core.errors import UserError
from flexchain_tools.measure.chain_statistics import link_table
from flexchain_tools.measure.dump import read_links, read_snapshot
from flexchain_tools.measure.run_folder import RunFolder

BEAD_COLUMNS = ("id", "mol", "type", "x", "y", "z", "vx", "vy", "vz", "radius")


def chain_polydata(atoms, links) -> vtk.vtkPolyData:
    """The beads (DataFrame indexed by id) as points and `links` (chain_statistics.link_table)
    as lines."""
    data = vtk.vtkPolyData()
    points = vtk.vtkPoints()
    points.SetData(numpy_to_vtk(atoms[["x", "y", "z"]].to_numpy(float), deep=True))
    data.SetPoints(points)
    point_data = data.GetPointData()
    for name, values in (("id", atoms.index.to_numpy(np.int64)),
                         ("mol", atoms["mol"].to_numpy(np.int64)),
                         ("type", atoms["type"].to_numpy(np.int64)),
                         ("radius", atoms["radius"].to_numpy(float)),
                         ("velocity", atoms[["vx", "vy", "vz"]].to_numpy(float))):
        point_data.AddArray(_array(name, values))
    point_data.SetActiveScalars("radius")

    ends = np.column_stack([atoms.index.get_indexer(links["batom1"]),
                            atoms.index.get_indexer(links["batom2"])])
    lines = vtk.vtkCellArray()
    lines.SetData(numpy_to_vtkIdTypeArray(np.arange(0, 2 * len(ends) + 1, 2), deep=True),
                  numpy_to_vtkIdTypeArray(ends.ravel(), deep=True))
    data.SetLines(lines)
    cell_data = data.GetCellData()
    for name, values in (("gap", links["gap_m"].to_numpy(float)),
                         ("tension", links["tension_n"].to_numpy(float)),
                         ("taut", (links["state"] == "taut").to_numpy(np.uint8))):
        cell_data.AddArray(_array(name, values))
    return data


def _array(name, values):
    array = numpy_to_vtk(np.ascontiguousarray(values), deep=True)
    array.SetName(name)
    return array


def write_vtp(data, path):
    with atomic_path(path) as temporary:
        writer = vtk.vtkXMLPolyDataWriter()
        writer.SetFileName(str(temporary))
        writer.SetInputData(data)
        writer.SetDataModeToBinary()
        if not writer.Write():
            raise UserError(f"vtk could not write {path}")


def write_pvd(entries, path):
    """A ParaView collection of (time in s, file relative to the .pvd's folder)."""
    rows = "".join(f'    <DataSet timestep="{time!r}" part="0" file={quoteattr(str(name))}/>\n'
                   for time, name in entries)
    write_text_atomic(path, '<?xml version="1.0"?>\n'
                            '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">\n'
                            f"  <Collection>\n{rows}  </Collection>\n</VTKFile>\n")


def write_run_paraview(run_dir, out_dir=None) -> Path:
    """vtp/chains_<step>.vtp for every step that has a bead and a links dump, and chains.pvd,
    in out_dir (default: the run folder); returns the .pvd's path."""
    run = RunFolder.open(run_dir)
    out_dir = Path(out_dir) if out_dir else run.path
    settings = run.settings()
    entries = []
    for step in run.steps():
        links_dump = run.links_path(step)
        if not links_dump.is_file():
            raise UserError(f"{links_dump} is missing: the links of step {step} are needed for "
                            "its .vtp")
        atoms = read_snapshot(run.dump_path(step), step, require=BEAD_COLUMNS).atoms
        links = read_links(links_dump, step)
        links.require_ids("drawing the links in ParaView")
        name = Path("vtp") / f"chains_{step}.vtp"
        write_vtp(chain_polydata(atoms, link_table(atoms, links, float(settings["l0"]))),
                  out_dir / name)
        entries.append((step * float(settings["dt"]), name))
    pvd = out_dir / "chains.pvd"
    write_pvd(entries, pvd)
    return pvd
