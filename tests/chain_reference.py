"""Independent reference values for bond_style chain/link (eq. 15 of docs/model.md) and helpers
that write the small LIGGGHTS data files and decks of tests/test_chain_link.py."""
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from flexchain_tools.measure.dump import read_local, read_snapshot
from flexchain_tools.running.liggghts import LiggghtsError, run_liggghts

STEEL = 7850.0      # kg/m^3
D0 = 2.0e-3         # m, the model's bead diameter
L0 = 1.0e-3         # m, the model's link elongation length


@dataclass
class LinkCoeffs:
    k_nt1: float
    k_nt2: float
    l0: float
    k_c: float
    beta: float = 0.0

    def bond_coeff(self, btype=1):
        damping = f" damping {_num(self.beta)}" if self.beta else ""
        return (f"bond_coeff {btype} {_num(self.k_nt1)} {_num(self.k_nt2)} {_num(self.l0)} "
                f"{_num(self.k_c)}{damping}")


def link_force(g, c: LinkCoeffs):
    """Eq. 15 integrated from g = 0: the force along the line of centres, > 0 pushing apart."""
    g = np.asarray(g, dtype=float)
    return np.where(g <= 0.0, -c.k_c * g,
                    np.where(g <= c.l0, -c.k_nt1 * g,
                             -(c.k_nt1 * c.l0 + c.k_nt2 * (g - c.l0))))


def link_stiffness(g, c: LinkCoeffs):
    g = np.asarray(g, dtype=float)
    return np.where(g <= 0.0, c.k_c, np.where(g <= c.l0, c.k_nt1, c.k_nt2))


def link_energy(g, c: LinkCoeffs):
    """The integral of -link_force over g from 0: E(0) = 0, continuous, convex."""
    g = np.asarray(g, dtype=float)
    s = g - c.l0
    return np.where(g <= 0.0, 0.5 * c.k_c * g**2,
                    np.where(g <= c.l0, 0.5 * c.k_nt1 * g**2,
                             0.5 * c.k_nt1 * c.l0**2 + c.k_nt1 * c.l0 * s + 0.5 * c.k_nt2 * s**2))


def bead_mass(d, density=STEEL):
    return density * np.pi * np.asarray(d, dtype=float)**3 / 6.0


@dataclass
class Beads:
    """Beads (positions, diameters, molecule ids, velocities) and links (1-based atom ids)."""
    x: np.ndarray
    d: np.ndarray
    mol: np.ndarray
    bonds: list = field(default_factory=list)
    v: np.ndarray = None

    @property
    def n(self):
        return len(self.x)


def make_beads(x, d=D0, mol=1, bonds=(), v=None):
    x = np.asarray(x, dtype=float).reshape(-1, 3)
    n = len(x)
    return Beads(x=x, d=np.broadcast_to(np.asarray(d, dtype=float), (n,)).copy(),
                 mol=np.broadcast_to(np.asarray(mol), (n,)).copy(), bonds=list(bonds),
                 v=None if v is None else np.asarray(v, dtype=float).reshape(-1, 3))


def join(*groups):
    """One bead set from several, renumbering atom ids and molecules."""
    xs, ds, mols, bonds, vs = [], [], [], [], []
    offset = 0
    mol_offset = 0
    for b in groups:
        xs.append(b.x)
        ds.append(b.d)
        mols.append(b.mol + mol_offset)
        vs.append(b.v if b.v is not None else np.zeros_like(b.x))
        bonds += [(i + offset, j + offset) for i, j in b.bonds]
        offset += b.n
        mol_offset = int(np.max(mols[-1]))
    return Beads(x=np.vstack(xs), d=np.concatenate(ds), mol=np.concatenate(mols), bonds=bonds,
                 v=np.vstack(vs))


def _num(v):
    """A float as the shortest text that reads back to the same double."""
    return repr(float(v))


def write_data(path, beads: Beads, box=0.01):
    """A data file for `atom_style hybrid granular molecular`, with full double precision."""
    lines = ["flexchain chain/link test", "",
             f"{beads.n} atoms", f"{len(beads.bonds)} bonds", "1 atom types", "1 bond types", ""]
    for axis in "xyz":
        lines.append(f"{_num(-box)} {_num(box)} {axis}lo {axis}hi")
    lines += ["", "Atoms", ""]
    for i in range(beads.n):
        x, y, z = beads.x[i]
        lines.append(f"{i + 1} 1 {_num(x)} {_num(y)} {_num(z)} {_num(beads.d[i])} {_num(STEEL)} "
                     f"{int(beads.mol[i])}")
    if beads.v is not None:
        lines += ["", "Velocities", ""]
        for i in range(beads.n):
            vx, vy, vz = beads.v[i]
            lines.append(f"{i + 1} {_num(vx)} {_num(vy)} {_num(vz)} 0.0 0.0 0.0")
    if beads.bonds:
        lines += ["", "Bonds", ""]
        for n, (i, j) in enumerate(beads.bonds, start=1):
            lines.append(f"{n} 1 {i} {j}")
    Path(path).write_text("\n".join(lines) + "\n")


def reference_forces(beads: Beads, c: LinkCoeffs, k_n=None):
    """Forces on each bead: eq. 15 (+ dashpot) on every link, and k_n*overlap (no damping,
    zero tangential history after run 0) on every overlapping pair that is not linked."""
    f = np.zeros_like(beads.x)
    v = beads.v if beads.v is not None else np.zeros_like(beads.x)
    m = bead_mass(beads.d)
    linked = set()
    for i, j in beads.bonds:
        a, b = i - 1, j - 1
        linked.add((min(a, b), max(a, b)))
        dx = beads.x[a] - beads.x[b]
        r = np.sqrt(dx[0] * dx[0] + dx[1] * dx[1] + dx[2] * dx[2])   # as the C++ code does
        g = r - (0.5 * beads.d[a] + 0.5 * beads.d[b])
        fr = float(link_force(g, c))
        k = float(link_stiffness(g, c))
        rdot = np.dot(v[a] - v[b], dx) / r
        fr -= 2.0 * c.beta * np.sqrt(0.5 * (m[a] + m[b]) * k) * rdot
        f[a] += fr * dx / r
        f[b] -= fr * dx / r
    if k_n is not None:
        for a in range(beads.n):
            for b in range(a + 1, beads.n):
                if (a, b) in linked:
                    continue
                dx = beads.x[a] - beads.x[b]
                r = np.linalg.norm(dx)
                overlap = 0.5 * (beads.d[a] + beads.d[b]) - r
                if overlap > 0.0:
                    f[a] += k_n * overlap * dx / r
                    f[b] -= k_n * overlap * dx / r
    return f


CONTACT = """\
fix  m1 all property/global kn peratomtypepair 1 {k_n}
fix  m2 all property/global kt peratomtypepair 1 {k_n}
fix  m3 all property/global gamman peratomtypepair 1 0.0
fix  m4 all property/global gammat peratomtypepair 1 0.0
fix  m5 all property/global coefficientFriction peratomtypepair 1 0.5
pair_style     gran model hooke/stiffness tangential {tangential}
pair_coeff     * *
"""

OUTPUT = """\
compute        ebond all pe bond
compute        bl all bond/local eng force
compute        bp all property/local batom1 batom2
compute        epa all pe/atom bond
dump           forces all custom {every} forces.dump id x y z vx vy vz fx fy fz c_epa
dump_modify    forces sort id format "%d %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g"
dump           links all local {every} links.dump c_bp[1] c_bp[2] c_bl[1] c_bl[2]
dump_modify    links format "%.17g %.17g %.17g %.17g"
thermo_style   custom step atoms c_ebond
thermo_modify  norm no
"""


def deck(coeffs: LinkCoeffs, data="data.beads", read=None, k_n=1.0e6, contact=True,
         newton_bond="off", newton_pair="off", neighbor="bin", tangential="history", procs="* * *", dt=1.0e-8, special="0 1 1", body="run 0",
         output=True, comm="communicate    single vel yes", every=1):
    """A deck for the beads of `data` (or `read`, e.g. 'read_restart file'), ending with `body`;
    the dumps write every `every` steps (the tests read the last snapshot)."""
    read = read or f"read_data      {data}"
    parts = [f"""\
units          si
atom_style     hybrid granular molecular
atom_modify    map array sort 0 0.0
boundary       f f f
newton         {newton_pair} {newton_bond}
processors     {procs}
{comm}
special_bonds  lj/coul {special}
{read}
neighbor       0.0005 {neighbor}
neigh_modify   delay 0
"""]
    if contact:
        parts.append(CONTACT.format(k_n=_num(k_n), tangential=tangential))
    if coeffs is not None:
        parts.append(f"bond_style     chain/link\n{coeffs.bond_coeff()}\n")
    parts.append(f"timestep       {_num(dt)}\nfix            integr all nve/sphere\n")
    if output:
        parts.append(OUTPUT.format(every=every))
    parts.append(body + "\n")
    return "".join(parts)


def dump_forces(workdir):
    return read_snapshot(Path(workdir) / "forces.dump").atoms


def dump_links(workdir):
    """Per-link energy and force from compute bond/local, keyed by the sorted atom-id pair."""
    df = read_local(Path(workdir) / "links.dump")
    df.columns = ["a", "b", "eng", "force"]
    a = df[["a", "b"]].min(axis=1).astype(int)
    b = df[["a", "b"]].max(axis=1).astype(int)
    df = df.assign(a=a, b=b)
    return df.drop_duplicates(["a", "b"]).set_index(["a", "b"]).sort_index()


def run_failing(workdir, deck_text, nprocs=1, binary=None):
    """Run a deck that must fail; return its ERROR line(s)."""
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    (workdir / "in.deck").write_text(deck_text)
    with pytest.raises(LiggghtsError) as failure:
        run_liggghts(workdir / "in.deck", workdir, nprocs=nprocs, binary=binary, timeout=120)
    return "\n".join(line for line in failure.value.output.splitlines()
                     if line.startswith("ERROR"))
