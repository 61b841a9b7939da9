"""Cost of bond_style chain/link (and of chain/link + angle_style chain/flex, case "chain") on
chains of 24 beads against the same beads unlinked.

Both cases use the same positions, atom style (hybrid granular molecular), contact model
(stock hooke/stiffness + tangential history), floor, gravity, time step and step count; the
only difference is the Bonds section (and so the special list that removes the linked pairs
from the contact neighbour list). The two run alternately, `--repeats` times each, in one
invocation. The machine is shared (2 cores), so the script prints for each case the minimum
and the median loop time (wall clock) and the median CPU time of the LIGGGHTS processes, and
the linked/unlinked ratio of each. `--harmonic` adds stock bond_style harmonic on the same
links as a yardstick for the cost of any bond loop.

    PYTHONPATH=scripts python benchmarks/chain_link_overhead.py [--chains 80] [--steps 4000]
"""
import argparse
import re
import resource
import statistics
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))

from flexchain_tools.running.liggghts import run_liggghts  # noqa: E402

D0 = 2.0e-3        # bead diameter, m
LINK = 2.5e-3      # centre distance along a chain: gap 0.5 mm, inside the soft range
ROW = 2.0e-3       # centre distance between neighbouring chains: touching
BEADS = 24

DECK = """\
units          si
atom_style     hybrid granular molecular
atom_modify    map array sort 0 0.0
boundary       f f f
newton         off off
communicate    single vel yes
special_bonds  lj/coul 0 1 1
read_data      {data}
neighbor       0.0005 bin
neigh_modify   delay 0
fix  m1 all property/global kn peratomtypepair 1 1.0e6
fix  m2 all property/global kt peratomtypepair 1 1.0e6
fix  m3 all property/global gamman peratomtypepair 1 1.0e5
fix  m4 all property/global gammat peratomtypepair 1 1.0e5
fix  m5 all property/global coefficientFriction peratomtypepair 1 0.5
pair_style     gran model hooke/stiffness tangential history
pair_coeff     * *
{bond}
timestep       5.0e-7
fix  floor all wall/gran model hooke/stiffness tangential history primitive type 1 zplane 0.0
fix  gravi all gravity 9.81 vector 0.0 0.0 -1.0
fix  integr all nve/sphere
thermo         1000
run            {steps}
"""

BONDS = {
    "linked": "bond_style     chain/link\nbond_coeff     1 50.0 5.0e5 0.001 2.0e6",
    "unlinked": "",
    # links plus the flex stop: the chains are straight, so every angle is free (theta = 180 deg
    # above theta0), the common case in a heap; only the cheap cos(theta) test runs
    "chain": ("bond_style     chain/link\nbond_coeff     1 50.0 5.0e5 0.001 2.0e6\n"
              "angle_style    chain/flex\nangle_coeff    1 10.0 140.0"),
    # the same links as stiff harmonic springs at their present length, a stock yardstick
    "harmonic": f"bond_style     harmonic\nbond_coeff     1 2.5e5 {LINK!r}",
}


def write_chains(path, chains, linked, angled=False):
    """`chains` straight chains of 24 beads along x, stacked in a rows x layers block."""
    rows = int(round(chains ** 0.5))
    layers = -(-chains // rows)
    atoms, bonds, angles = [], [], []
    for c in range(chains):
        y = (c % rows) * ROW
        z = 0.5 * D0 + (c // rows) * ROW
        for k in range(BEADS):
            atoms.append(f"{len(atoms) + 1} 1 {k * LINK!r} {y!r} {z!r} {D0!r} 7850.0 {c + 1}")
            if linked and k > 0:
                bonds.append(f"{len(bonds) + 1} 1 {len(atoms) - 1} {len(atoms)}")
            if angled and k > 1:
                n = len(atoms)
                angles.append(f"{len(angles) + 1} 1 {n - 2} {n - 1} {n}")
    lo, hi = -0.01, BEADS * LINK + 0.01
    text = [f"chains of {BEADS}, linked={linked}", "", f"{len(atoms)} atoms",
            f"{len(bonds)} bonds", f"{len(angles)} angles", "1 atom types", "1 bond types",
            "1 angle types", "",
            f"{lo} {hi} xlo xhi", f"-0.01 {rows * ROW + 0.01} ylo yhi",
            f"-0.001 {layers * ROW + 0.02} zlo zhi", "", "Atoms", "", *atoms]
    if bonds:
        text += ["", "Bonds", "", *bonds]
    if angles:
        text += ["", "Angles", "", *angles]
    Path(path).write_text("\n".join(text) + "\n")
    return len(atoms)


def loop_time(output):
    match = re.search(r"^Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps", output,
                      re.MULTILINE)
    return float(match.group(1))


def cpu_seconds():
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def section_times(output):
    return {name: float(value) for name, value in
            re.findall(r"^(Pair|Bond|Neigh|Comm)\s+time \(%\) = ([0-9.eE+-]+)", output,
                       re.MULTILINE)}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--chains", type=int, default=80)
    parser.add_argument("--steps", type=int, default=4000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--nprocs", type=int, default=1)
    parser.add_argument("--harmonic", action="store_true",
                        help="also time stock bond_style harmonic on the same links")
    args = parser.parse_args(argv)

    names = ["linked", "unlinked", "chain"] + (["harmonic"] if args.harmonic else [])
    wall = {name: [] for name in names}
    cpu = {name: [] for name in names}
    sections = {}
    with tempfile.TemporaryDirectory(prefix="chain-link-bench-") as tmp:
        tmp = Path(tmp)
        for name in names:
            nbeads = write_chains(tmp / f"data.{name}", args.chains, name != "unlinked",
                                  angled=name == "chain")
            (tmp / f"in.{name}").write_text(
                DECK.format(data=f"data.{name}", bond=BONDS[name], steps=args.steps))
        for _ in range(args.repeats):
            for name in names:   # alternate, so that load changes hit every case alike
                before = cpu_seconds()
                output = run_liggghts(tmp / f"in.{name}", tmp, nprocs=args.nprocs)
                cpu[name].append(cpu_seconds() - before)
                wall[name].append(loop_time(output))
                sections[name] = section_times(output)

    bead_steps = nbeads * args.steps
    print(f"{args.chains} chains x {BEADS} beads = {nbeads} beads, {args.steps} steps, "
          f"{args.nprocs} MPI rank(s), {args.repeats} alternating repeats")
    for name in names:
        times = ", ".join(f"{t:.3f}" for t in wall[name])
        print(f"{name:9s} loop time min {min(wall[name]):.3f} s, median "
              f"{statistics.median(wall[name]):.3f} s ({times}); "
              f"process CPU median {statistics.median(cpu[name]):.3f} s; "
              f"min {1e9 * min(wall[name]) * args.nprocs / bead_steps:.1f} ns per bead-step; "
              f"last run's sections (s): {sections[name]}")
    for name in names[:1] + names[2:]:
        ratios = [min(wall[name]) / min(wall["unlinked"]),
                  statistics.median(wall[name]) / statistics.median(wall["unlinked"]),
                  statistics.median(cpu[name]) / statistics.median(cpu["unlinked"])]
        print(f"{name} / unlinked: min loop {ratios[0]:.3f}, median loop {ratios[1]:.3f}, "
              f"median CPU {ratios[2]:.3f}")


if __name__ == "__main__":
    main()
