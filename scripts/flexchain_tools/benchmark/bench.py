"""`flexchain bench`: the model's cost in flexchain, in stock LIGGGHTS and in LAMMPS, side by side.

Every case starts from a cached settled packing (bench_packing), the same for every run of a
case, and times `steps` steps after a warm-up. The repeats run round-robin over all cases and
rank counts, alternating the order, so that a disturbance of the shared machine spreads over
every case instead of hitting one.
Each run is its own process; its peak memory is the largest resident set of its ranks.

Cases:
  chains         flexchain: hooke/ratio + linear, chain/link, chain/flex, chains of M = 24
  unlinked       as many beads without links (M = 1), settled on their own (see bench_packing)
  stock          stock LIGGGHTS hooke/stiffness + tangential history + epsd2 on the unlinked beads
  lammps         LAMMPS pair granular, bond/angle table on the chains (lammps_case,
                 docs/lammps-mapping.md)
  lammps-lepton  the same with bond/angle lepton: a smoothly switched tether and flex lock
                 (lammps_lepton)
"""
import json
import os
import platform
import re
import signal
import subprocess
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

import pandas as pd

from flexchain_tools.benchmark import lammps_case, lammps_env
from flexchain_tools.benchmark.bench_packing import BENCH_DECK
from flexchain_tools.core.atomic import atomic_path, write_text_atomic
from flexchain_tools.core.checkout import INPUTS
from flexchain_tools.core.errors import UserError
from flexchain_tools.running.deck_runner import liggghts_version
from flexchain_tools.running.liggghts import REPO_ROOT, liggghts_command
from flexchain_tools.running.run_log import SECTIONS, failure, last_run_timing, thermo_tables

SCRIPTS = REPO_ROOT / "scripts"
CASES = ("chains", "unlinked", "stock", "lammps", "lammps-lepton")
# Which packing each case runs on: the chains, or as many beads settled without links.
CASE_PACKING = {"chains": "chains", "lammps": "chains", "lammps-lepton": "chains",
                "unlinked": "beads", "stock": "beads"}
# The LAMMPS cases and how each writes the links (lammps_case.LINK_DECKS); the others run LIGGGHTS.
LAMMPS_LINKS = {"lammps": "table", "lammps-lepton": "lepton"}
CASE_WIDTH = max(map(len, CASES))   # the case column of the printed tables
RUN_TIMEOUT = 3600.0   # s, one run of one case
BREAKDOWN = SECTIONS     # the timing sections of both codes, under common names


@dataclass(frozen=True)
class BenchOptions:
    steps: int = 2000
    warmup: int = 200
    repeats: int = 3
    nprocs: tuple = (1, 2)
    cases: tuple = CASES
    newton_bond: str = "off"

    def validate(self):
        if self.steps < 1:
            raise UserError(f"--steps must be at least 1, got {self.steps}")
        if self.warmup < 0:
            raise UserError(f"--warmup must be at least 0, got {self.warmup}")
        if self.repeats < 1:
            raise UserError(f"--repeats must be at least 1 (the median of 3 is the default), "
                            f"got {self.repeats}")
        if not self.nprocs or min(self.nprocs) < 1:
            raise UserError(f"--np takes rank counts of at least 1, got {list(self.nprocs)}")
        unknown = set(self.cases) - set(CASES)
        if unknown or not self.cases:
            raise UserError(f"--cases takes some of {', '.join(CASES)}, got {list(self.cases)}")
        if self.newton_bond not in ("on", "off"):
            raise UserError(f"--newton-bond must be on or off, got {self.newton_bond}")


@dataclass
class RunResult:
    case: str
    nprocs: int
    repeat: int
    atoms: int
    steps: int
    loop_time: float           # s, the timed run
    contact_pairs: float       # touching bead pairs, mean over the timed run's thermo rows
    peak_rss_mb: float         # the largest resident set of one rank
    breakdown: dict            # s per section of the timed run

    @property
    def bead_steps_per_second(self) -> float:
        return self.atoms * self.steps / self.loop_time


def run_measured(command, cwd: Path, output_path: Path, timeout=RUN_TIMEOUT):
    """Run `command` with its output in `output_path`; return (exit code, peak RSS in MB).

    The command runs under benchmark.peak_memory, in a process group of its own, so that a
    timeout or an interrupt stops every rank."""
    peak_file = output_path.with_suffix(".peak_kb").resolve()   # the command runs in `cwd`
    wrapped = [sys.executable, "-m", "flexchain_tools.benchmark.peak_memory", str(peak_file),
               *map(str, command)]
    with open(output_path, "w") as out:
        process = subprocess.Popen(wrapped, cwd=cwd, stdout=out, stderr=subprocess.STDOUT,
                                   stdin=subprocess.DEVNULL, start_new_session=True,
                                   env={**os.environ, "PYTHONPATH": str(SCRIPTS)})
        try:
            code = process.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            raise UserError(f"{' '.join(map(str, command))} ran longer than {timeout:.0f} s; "
                            f"output: {output_path}") from None
        finally:
            if process.poll() is None:
                os.killpg(process.pid, signal.SIGKILL)
                process.wait()
    peak = float(peak_file.read_text()) / 1024.0 if peak_file.is_file() else float("nan")
    return code, peak


def mean_contacts(log_text: str) -> float:
    """The mean touching-pair count over the last run's thermo rows: the bench decks print it
    as the thermo column `v_contacts` (LIGGGHTS shortens the header to `contacts`)."""
    table = thermo_tables(log_text)[-1]
    column = "v_contacts" if "v_contacts" in table else "contacts"
    return float(table[column].mean())


class Bench:
    """The runs of one `flexchain bench`, in the folder `out`."""

    def __init__(self, packings: dict, options: BenchOptions, out: Path, log=print):
        self.packings = packings      # CASE_PACKING's names -> Packing
        self.options = options
        self.out = out
        self.log = log
        self.results = []
        self.versions = {}

    # --- one run --------------------------------------------------------------------------------

    def _liggghts_command(self, case, nprocs):
        packing = self.packings[CASE_PACKING[case]]
        variables = {"inputs": INPUTS, "data_file": packing.path("packing.data"),
                     "half_width": packing.half_width, "warmup": self.options.warmup,
                     "steps": self.options.steps, "stock": int(case == "stock"),
                     "newton_bond": self.options.newton_bond}
        return liggghts_command(BENCH_DECK, nprocs, variables, log_file="log.liggghts")

    def _lammps_command(self, case, nprocs, run_dir):
        packing = self.packings[CASE_PACKING[case]]
        return lammps_case.bench_command(packing.path("packing.data"), run_dir,
                                         nprocs=nprocs, steps=self.options.steps,
                                         warmup=self.options.warmup,
                                         half_width=packing.half_width, links=LAMMPS_LINKS[case])

    def run_case(self, case, nprocs, repeat) -> RunResult:
        run_dir = self.out / "runs" / f"{case}-np{nprocs}-rep{repeat}"
        run_dir.mkdir(parents=True, exist_ok=True)
        on_lammps = case in LAMMPS_LINKS
        if on_lammps:
            command = self._lammps_command(case, nprocs, run_dir)
        else:
            command = self._liggghts_command(case, nprocs)
        code, peak = run_measured(command, run_dir, run_dir / "screen.txt")
        text = (run_dir / "screen.txt").read_text(errors="replace")
        program = "LAMMPS" if on_lammps else "LIGGGHTS"
        reason = failure(text, code, program)
        if reason:
            raise UserError(f"bench case {case} on {nprocs} rank(s) failed: {reason} "
                            f"(output: {run_dir / 'screen.txt'})")
        timing = last_run_timing(text, program)
        if on_lammps:
            if "lammps" not in self.versions:        # `lmp -h` takes seconds: once
                self.versions["lammps"] = lammps_env.lammps_version()
        else:
            self.versions.setdefault("liggghts", liggghts_version(text))
        if timing["steps"] != self.options.steps or timing["nprocs"] != nprocs:
            raise UserError(f"bench case {case}: the last run has {timing['steps']} steps on "
                            f"{timing['nprocs']} procs, expected {self.options.steps} on "
                            f"{nprocs} (output: {run_dir / 'screen.txt'})")
        return RunResult(case, nprocs, repeat, timing["atoms"], timing["steps"],
                         timing["loop_time"], mean_contacts(text), peak,
                         timing["breakdown"])

    # --- all runs -------------------------------------------------------------------------------

    def schedule(self):
        """(case, nprocs, repeat) round-robin, every other repeat in reverse order."""
        order = [(case, n) for n in self.options.nprocs for case in self.options.cases]
        for repeat in range(1, self.options.repeats + 1):
            for case, n in (order if repeat % 2 else order[::-1]):
                yield case, n, repeat

    def run(self):
        if set(LAMMPS_LINKS) & set(self.options.cases):
            lammps_env.ensure_lammps_env()   # before any run: a failing install wastes nothing
        planned = list(self.schedule())
        for k, (case, nprocs, repeat) in enumerate(planned, 1):
            result = self.run_case(case, nprocs, repeat)
            self.results.append(result)
            self.log(f"[{k}/{len(planned)}] {case:{CASE_WIDTH}s} np {nprocs} repeat {repeat}: "
                     f"{result.loop_time:.3f} s, {result.bead_steps_per_second:.3e} bead-steps/s")

    # --- results --------------------------------------------------------------------------------

    def runs_table(self) -> pd.DataFrame:
        rows = []
        for r in self.results:
            row = {"case": r.case, "np": r.nprocs, "repeat": r.repeat, "atoms": r.atoms,
                   "steps": r.steps, "loop_time_s": r.loop_time, "contact_pairs": r.contact_pairs,
                   "bead_steps_per_s": r.bead_steps_per_second, "peak_rss_mb": r.peak_rss_mb}
            row.update({f"{name}_s": r.breakdown[name] for name in BREAKDOWN})
            rows.append(row)
        return pd.DataFrame(rows)

    def write(self, command_line: str) -> dict:
        runs = self.runs_table()
        summary = summary_table(runs)
        ratios = target_ratios(summary, self.options.nprocs, self.options.cases)
        report = {
            "command": command_line,
            "machine": machine_facts(),
            "versions": self.versions,
            "options": {**asdict(self.options), "nprocs": list(self.options.nprocs),
                        "cases": list(self.options.cases)},
            "packings": {name: {**asdict(p), "folder": str(p.folder)}
                         for name, p in self.packings.items()},
            "summary": summary.to_dict(orient="records"),
            "ratios": ratios,
            "runs": runs.to_dict(orient="records"),
        }
        with atomic_path(self.out / "bench.csv") as temporary:
            summary.to_csv(temporary, index=False, float_format="%.6g")
        with atomic_path(self.out / "runs.csv") as temporary:
            runs.to_csv(temporary, index=False, float_format="%.6g")
        # bench.json last: its presence means the benchmark is complete.
        write_text_atomic(self.out / "bench.json", json.dumps(report, indent=2) + "\n")
        return report


def summary_table(runs: pd.DataFrame) -> pd.DataFrame:
    """The median over the repeats of each case and rank count of a runs table (one row per run,
    the columns of Bench.runs_table), in the order of CASES, then by rank count."""
    columns = (["atoms", "steps", "contact_pairs", "loop_time_s", "bead_steps_per_s",
                "peak_rss_mb"] + [f"{n}_s" for n in BREAKDOWN])
    summary = runs.groupby(["case", "np"], sort=False)[columns].median()
    summary.insert(0, "repeats", runs.groupby(["case", "np"], sort=False).size())
    # contact throughput: touching-pair steps per second of Pair time
    summary["contact_steps_per_pair_s"] = (summary["contact_pairs"] * summary["steps"]
                                           / summary["pair_s"])
    order = {case: i for i, case in enumerate(CASES)}
    summary = summary.reset_index()
    summary["_order"] = summary["case"].map(order)
    return summary.sort_values(["_order", "np"]).drop(columns="_order").reset_index(drop=True)


def target_ratios(summary: pd.DataFrame, nprocs, cases) -> list:
    """The ratios of docs/bench.md from a summary table's medians, each {ratio, value, target}
    (target None: reported, not judged); a ratio whose cases did not run is left out."""
    def median(case, n, column="bead_steps_per_s"):
        row = summary[(summary["case"] == case) & (summary["np"] == n)]
        return float(row[column].iloc[0]) if len(row) else None

    found = []

    def add(name, a, b, target):
        if a is not None and b is not None:
            found.append({"ratio": name, "value": a / b, "target": target})

    contact = "contact_steps_per_pair_s"
    for n in nprocs:
        add(f"chains / unlinked throughput, np {n}", median("chains", n),
            median("unlinked", n), 0.90)
        add(f"chains / stock contact throughput (per touching pair), np {n}",
            median("chains", n, contact), median("stock", n, contact), 0.95)
        add(f"unlinked / stock contact throughput (per touching pair), np {n}",
            median("unlinked", n, contact), median("stock", n, contact), None)
        for lammps in LAMMPS_LINKS:   # ours must beat either way of writing the model in LAMMPS
            add(f"chains / {lammps} throughput, np {n}", median("chains", n),
                median(lammps, n), 1.5)
    for n in nprocs:
        if n > 1 and 1 in nprocs:
            for case in cases:
                add(f"{case}: np {n} / np 1 throughput", median(case, n), median(case, 1),
                    1.8 if case == "chains" else None)
    return found


def missed_targets(ratios) -> list:
    """The ratios of target_ratios that have a target and fall short of it."""
    return [r for r in ratios if r["target"] is not None and r["value"] < r["target"]]


def verdict(value: float, target) -> str:
    """'', or whether a ratio meets its target (at least the target)."""
    if target is None:
        return ""
    return f"  (target >= {target:g}: {'met' if value >= target else 'NOT met'})"


def machine_facts() -> dict:
    model = "unknown"
    try:
        match = re.search(r"^model name\s*: (.*)$", Path("/proc/cpuinfo").read_text(),
                          re.MULTILINE)
        model = match.group(1) if match else model
    except OSError:
        pass
    return {"cpu": model, "cores": os.cpu_count(), "load_average": os.getloadavg(),
            "platform": platform.platform()}


def format_report(report: dict) -> str:
    """The summary table and the ratios, as printed by `flexchain bench`."""
    lines = [f"{'case':{CASE_WIDTH}s} {'np':>2s} {'atoms':>6s} {'contacts':>8s} "
             f"{'bead-steps/s':>12s} {'loop (s)':>9s} "
             + " ".join(f"{n:>7s}" for n in ("pair", "bond", "neigh", "comm", "modify", "other"))
             + f" {'peak MB':>8s}"]
    for row in report["summary"]:
        lines.append(f"{row['case']:{CASE_WIDTH}s} {row['np']:>2d} {row['atoms']:6.0f} "
                     f"{row['contact_pairs']:8.0f} {row['bead_steps_per_s']:12.4g} "
                     f"{row['loop_time_s']:9.3f} "
                     + " ".join(f"{row[f'{n}_s']:7.3f}"
                                for n in ("pair", "bond", "neigh", "comm", "modify", "other"))
                     + f" {row['peak_rss_mb']:8.1f}")
    lines.append("")
    for ratio in report["ratios"]:
        lines.append(f"{ratio['ratio']}: {ratio['value']:.3f}"
                     f"{verdict(ratio['value'], ratio['target'])}")
    return "\n".join(lines)
