"""inputs/slurm/heap.sbatch under a real SLURM: the test stands up a single-node cluster on
localhost from Debian's slurm-wlm and munge (installed by scripts/flexchain), submits the job
with the quick preset on 2 tasks, waits for it and stops the daemons again. SLURM that cannot
start is a failure with the daemons' logs, never a skip."""
import json
import os
import re
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd
import pytest

from flexchain_tools.running.liggghts import REPO_ROOT

PROGRAMS = ("mungekey", "munged", "slurmctld", "slurmd", "sbatch", "scontrol", "sinfo")
JOB_TIMEOUT = 900      # s: the quick preset takes about a minute on 2 ranks
FINAL_STATES = {"COMPLETED", "FAILED", "CANCELLED", "TIMEOUT", "NODE_FAIL", "OUT_OF_MEMORY",
                "PREEMPTED", "BOOT_FAIL", "DEADLINE"}


def _free_port():
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


class LocalSlurm:
    """munged, slurmctld and slurmd for one node, everything under `root`."""

    def __init__(self, root: Path):
        self.root = root
        self.processes = []
        self.munge = root / "munge"
        self.slurm = root / "slurm"
        self.socket = self.munge / "munge.socket"
        self.conf = self.slurm / "slurm.conf"
        self.env = {**os.environ, "SLURM_CONF": str(self.conf)}

    def start(self):
        for folder in (self.munge, self.slurm / "state", self.slurm / "spool",
                       self.slurm / "log"):
            folder.mkdir(parents=True)
        shutil.chown(self.munge, "munge", "munge")   # munged wants its files its own
        key = self.munge / "munge.key"
        subprocess.run(["mungekey", "--create", f"--keyfile={key}"], check=True, user="munge",
                       group="munge", extra_groups=[], capture_output=True, text=True)
        self._spawn(["munged", "-F", f"--key-file={key}", f"--socket={self.socket}",
                     f"--pid-file={self.munge / 'munged.pid'}",
                     f"--log-file={self.munge / 'munged.log'}",
                     f"--seed-file={self.munge / 'munged.seed'}"],
                    user="munge", group="munge", extra_groups=[])
        self._wait(lambda: self.socket.exists(), 30, "munged did not create its socket")
        self.conf.write_text(self._conf())
        log = self.slurm / "log"
        self._spawn(["slurmctld", "-D", "-f", str(self.conf)], stdout=log / "slurmctld.out")
        self._spawn(["slurmd", "-D", "-f", str(self.conf)], stdout=log / "slurmd.out")
        self._wait(self._node_idle, 60, "the node did not become idle")

    def _conf(self) -> str:
        host = socket.gethostname().split(".")[0]
        s = self.slurm
        return "\n".join([
            "ClusterName=flexchain-test",
            f"SlurmctldHost={host}(127.0.0.1)",
            f"SlurmctldPort={_free_port()}", f"SlurmdPort={_free_port()}",
            "AuthType=auth/munge", f"AuthInfo=socket={self.socket}", "CredType=cred/munge",
            "SlurmUser=root", "SlurmdUser=root",
            f"StateSaveLocation={s / 'state'}", f"SlurmdSpoolDir={s / 'spool'}",
            f"SlurmctldPidFile={s / 'slurmctld.pid'}", f"SlurmdPidFile={s / 'slurmd.pid'}",
            f"SlurmctldLogFile={s / 'log' / 'slurmctld.log'}",
            f"SlurmdLogFile={s / 'log' / 'slurmd.log'}",
            "ProctrackType=proctrack/linuxproc", "TaskPlugin=task/none",
            "JobAcctGatherType=jobacct_gather/none",
            "AccountingStorageType=accounting_storage/none",
            "MpiDefault=none", "ReturnToService=2", "MinJobAge=3600",
            "SelectType=select/cons_tres", "SelectTypeParameters=CR_Core",
            "SlurmdParameters=config_overrides",   # CPUs as given, whatever the topology
            f"NodeName={host} NodeAddr=127.0.0.1 CPUs={os.cpu_count()} State=UNKNOWN",
            "PartitionName=test Nodes=ALL Default=YES MaxTime=INFINITE State=UP", ""])

    def _spawn(self, command, stdout=None, **options):
        out = open(stdout, "w") if stdout else subprocess.DEVNULL
        self.processes.append(subprocess.Popen(command, stdout=out, stderr=subprocess.STDOUT,
                                               stdin=subprocess.DEVNULL, env=self.env,
                                               **options))

    def _wait(self, ready, timeout, what):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if ready():
                return
            dead = [p.args[0] for p in self.processes if p.poll() is not None]
            if dead:
                pytest.fail(f"{', '.join(dead)} stopped while SLURM started:\n{self.logs()}")
            time.sleep(0.5)
        pytest.fail(f"{what} within {timeout} s:\n{self.logs()}")

    def _node_idle(self):
        state = self.run(["sinfo", "-h", "-o", "%T"], check=False)
        return state.returncode == 0 and state.stdout.strip() == "idle"

    def run(self, command, check=True):
        result = subprocess.run(command, env=self.env, capture_output=True, text=True,
                                timeout=60)
        if check and result.returncode != 0:
            pytest.fail(f"{' '.join(command)} failed: {result.stderr}\n{self.logs()}")
        return result

    def logs(self) -> str:
        parts = []
        for path in sorted(self.root.rglob("*.log")) + sorted(self.root.rglob("*.out")):
            lines = path.read_text(errors="replace").splitlines()[-25:]
            parts.append(f"--- {path.name}\n" + "\n".join(lines))
        return "\n".join(parts)

    def stop(self):
        for process in reversed(self.processes):   # slurmd, slurmctld, then munged
            if process.poll() is None:
                process.terminate()
                try:
                    process.wait(timeout=30)
                except subprocess.TimeoutExpired:
                    process.kill()
                    process.wait()


@pytest.fixture(scope="module")
def slurm():
    missing = [name for name in PROGRAMS if shutil.which(name) is None]
    if missing:
        pytest.fail(f"{', '.join(missing)} not found: scripts/flexchain installs Debian's "
                    "slurm-wlm and munge (as root)")
    if os.geteuid() != 0:
        pytest.fail("a local SLURM needs root here (SlurmUser=root, munged as user munge)")
    root = Path(tempfile.mkdtemp(prefix="flexchain-slurm-"))
    root.chmod(0o755)                     # munged, as user munge, reaches its folder
    cluster = LocalSlurm(root)
    try:
        cluster.start()
        yield cluster
    finally:
        cluster.stop()
        shutil.rmtree(root, ignore_errors=True)


def job_fields(cluster, job_id) -> dict:
    text = cluster.run(["scontrol", "show", "job", "-o", job_id]).stdout
    return dict(field.split("=", 1) for field in text.split() if "=" in field)


def test_the_sbatch_job_runs_a_quick_heap_on_two_tasks(slurm, liggghts_binary):
    flexchain = REPO_ROOT / ".venv" / "bin" / "flexchain"
    assert flexchain.is_file(), f"{flexchain} is missing: scripts/flexchain installs it"
    job_dir = slurm.root / "job"
    job_dir.mkdir()
    run_dir = job_dir / "run"
    submitted = slurm.run([
        "sbatch", "--parsable", "-n", "2", "--chdir", str(job_dir),
        "--output", str(job_dir / "job-%j.out"),
        f"--export=ALL,PRESET=quick,CHAIN_LENGTH=12,MU=0.3,RUN_DIR={run_dir},"
        f"FLEXCHAIN_REPO={REPO_ROOT}",
        str(REPO_ROOT / "inputs" / "slurm" / "heap.sbatch")])
    job_id = submitted.stdout.strip().split(";")[0]
    deadline = time.monotonic() + JOB_TIMEOUT
    while True:
        fields = job_fields(slurm, job_id)
        if fields["JobState"] in FINAL_STATES:
            break
        if time.monotonic() > deadline:
            slurm.run(["scancel", job_id], check=False)
            pytest.fail(f"job {job_id} not done after {JOB_TIMEOUT} s "
                        f"({fields['JobState']}):\n{slurm.logs()}")
        time.sleep(3)
    output = (job_dir / f"job-{job_id}.out").read_text(errors="replace")
    assert fields["JobState"] == "COMPLETED" and fields["ExitCode"] == "0:0", \
        f"{fields['JobState']} {fields['ExitCode']}\n{output[-3000:]}\n{slurm.logs()}"
    assert fields["NumTasks"] == "2"
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["status"] == "complete"
    assert summary["inputs"]["nprocs"] == 2 and summary["inputs"]["preset"]["name"] == "quick"
    assert summary["inputs"]["chain_length"] == 12 and summary["inputs"]["mu"] == 0.3
    regime = summary["outputs"]["regime"]
    assert regime in ("pile", "partial", "column", "layer")
    assert f"{regime}: " in output          # what heap prints about the heap it measured
    assert "on 2 procs" in (run_dir / "log.liggghts").read_text()
    assert (run_dir / "chains.pvd").is_file()
    # submitted again, the job finds the complete run and only prints its result
    again = slurm.run(["sbatch", "--parsable", "--wait", "-n", "2", "--chdir", str(job_dir),
                       "--output", str(job_dir / "again-%j.out"),
                       f"--export=ALL,PRESET=quick,MU=0.3,RUN_DIR={run_dir},"
                       f"FLEXCHAIN_REPO={REPO_ROOT}",
                       str(REPO_ROOT / "inputs" / "slurm" / "heap.sbatch")])
    again_id = again.stdout.strip().split(";")[0]
    assert job_fields(slurm, again_id)["JobState"] == "COMPLETED"
    assert f"{regime}: " in (job_dir / f"again-{again_id}.out").read_text()
    assert not list(run_dir.glob("log.resume*"))


def test_a_sweep_runs_as_one_job_array_and_collects_what_it_gives_without_slurm(
        slurm, liggghts_binary, tmp_path):
    grid = ["--preset", "quick", "--beads", 240, "--chain-length", 12, "--mu", 0.3, 0.5,
            "--replicas", 2, "--np", 2]

    def sweep(out, *extra):
        result = subprocess.run(
            [sys.executable, "-m", "flexchain_tools", "sweep", *map(str, grid), "--out",
             str(out), *extra], cwd=REPO_ROOT, capture_output=True, text=True, timeout=900,
            env={**slurm.env, "PYTHONPATH": str(REPO_ROOT / "scripts")})
        assert result.returncode == 0, result.stderr[-3000:]
        return result.stdout

    out = tmp_path / "slurm"
    submitted = sweep(out, "--slurm")
    job_id = re.search(r"submitted 4 heap\(s\) as SLURM job array (\d+)", submitted).group(1)
    assert not (out / "results.csv").exists()
    assert "run the same command again to collect the results" in submitted
    deadline = time.monotonic() + JOB_TIMEOUT
    while slurm.run(["squeue", "--noheader", "--array", "-j", job_id]).stdout.strip():
        assert time.monotonic() < deadline, f"job {job_id} not done:\n{slurm.logs()}"
        time.sleep(3)
    states = {job_fields(slurm, f"{job_id}_{k}")["JobState"] for k in range(4)}
    assert states == {"COMPLETED"}, slurm.logs()
    sweep(out, "--slurm")                                  # collects
    local = tmp_path / "local"
    sweep(local, "--jobs", "1")
    with_slurm, without = (pd.read_csv(folder / "results.csv").drop(columns="run_dir")
                           for folder in (out, local))
    assert len(with_slurm) == 6 and (with_slurm["row"] == "replica").sum() == 4
    pd.testing.assert_frame_equal(with_slurm, without)


@pytest.mark.parametrize("protocol, overrides", [
    ("pour", {}), ("pour", {"beads": 1008, "kn": 1e5, "base": "flat"}),
    ("lift", {"lift_speed": 0.016, "aspect_ratio": 2.5, "seed": 7}), ("lift", {"mu": 0.123456}),
    ("lift", {"tube_diameter": 0.016, "aspect_ratio": 4}),
    ("lift", {"tube_diameter": 0.022, "beads": 1200, "lift_speed": 0.01}),
    ("funnel", {}), ("funnel", {"beads": 3228, "kn": 1e5, "seed": 3})])
def test_an_array_task_gets_the_heap_options_of_its_case(protocol, overrides):
    from flexchain_tools.cli import build_parser
    from flexchain_tools.commands.heap import case_from_args
    from flexchain_tools.model.heap_case import make_case
    from flexchain_tools.running.slurm_array import heap_options
    mu = overrides.pop("mu", 0.3)
    case = make_case(protocol, 12, mu, "quick", **overrides)
    args = build_parser().parse_args(["heap", *heap_options(case)])
    assert case_from_args(args) == case


FAKE_TASK = """#!/bin/bash
set -euo pipefail
line=$(sed -n "$((SLURM_ARRAY_TASK_ID + 1))p" "$TASK_FILE")
eval "options=($line)"
exec {python} {fake} "${{options[@]}}"
"""
FAKE_HEAP = """import sys
sys.path[:0] = [{scripts!r}, {tests!r}]
from flexchain_tools.cli import build_parser
from flexchain_tools.commands.heap import case_from_args
from study_fakes import FakeHeaps
args = build_parser().parse_args(["heap", *sys.argv[1:]])
case = case_from_args(args)
if case.seed == 2 and case.mu == 0.5:
    sys.exit("flexchain heap: error: LIGGGHTS stopped: a test failure")
FakeHeaps(lambda c: {{"regime": "pile", "angle": 30 + c.seed + 10 * c.mu}})(case, args.out)
"""


@pytest.fixture
def fake_tasks(slurm, tmp_path, monkeypatch):
    """Array tasks that run a stand-in for heap.sbatch (study_fakes.FakeHeaps writes each task's
    summary.json) on the test's cluster; returns a function that waits for the queue to empty."""
    from flexchain_tools.running import slurm_array
    fake = tmp_path / "fake_heap.py"
    fake.write_text(FAKE_HEAP.format(scripts=str(REPO_ROOT / "scripts"),
                                     tests=str(REPO_ROOT / "tests")))
    script = tmp_path / "task.sbatch"
    script.write_text(FAKE_TASK.format(python=sys.executable, fake=fake))
    monkeypatch.setattr(slurm_array, "BATCH_SCRIPT", script)
    monkeypatch.setenv("SLURM_CONF", str(slurm.conf))

    def wait_for_the_queue():
        deadline = time.monotonic() + 300
        while slurm.run(["squeue", "--noheader"]).stdout.strip():
            assert time.monotonic() < deadline, slurm.logs()
            time.sleep(1)

    return wait_for_the_queue


def test_array_tasks_are_followed_and_a_failed_one_is_reported_and_submitted_again(
        fake_tasks, tmp_path, capsys):
    """The job array's bookkeeping: pending, collected, a failed task reported, then
    resubmitted."""
    from flexchain_tools.cli import main
    out = tmp_path / "sweep"
    command = ["sweep", "--preset", "quick", "--chain-length", "12", "--mu", "0.3", "0.5",
               "--replicas", "2", "--np", "1", "--slurm", "--out", str(out)]
    wait_for_the_queue = fake_tasks
    assert main(command) == 0
    assert "submitted 4 heap(s) as SLURM job array" in capsys.readouterr().out
    wait_for_the_queue()
    assert main(command) == 1                               # collected, one replica failed
    results = pd.read_csv(out / "results.csv")
    failed = results[results["regime"] == "failed"]
    assert len(failed) == 1 and failed.iloc[0]["seed"] == 2 and failed.iloc[0]["mu"] == 0.5
    assert "LIGGGHTS stopped: a test failure" in failed.iloc[0]["error"]
    assert (results["regime"] == "pile").sum() == 3 + 2     # 3 replicas, 2 aggregates
    capsys.readouterr()
    assert main(command) == 0                               # the failed one goes again
    assert "submitted 1 heap(s)" in capsys.readouterr().out
    wait_for_the_queue()
    assert main(command) == 1                               # and fails again, alone
    assert len(json.loads((out / "slurm" / "tasks.json").read_text())) == 4


def test_a_heap_runs_as_a_job_array_with_its_processor_grids(fake_tasks, tmp_path, capsys):
    from flexchain_tools.cli import main
    out = tmp_path / "heap"
    command = ["heap", "--protocol", "lift", "--preset", "quick", "--mu", "0.3", "--replicas",
               "2", "--np", "1", "--processors", "1x1x1", "--slurm", "--out", str(out)]
    assert main(command) == 0
    assert "submitted 2 heap(s) as SLURM job array" in capsys.readouterr().out
    tasks = (out / "slurm" / "array-1.tasks").read_text().splitlines()
    assert len(tasks) == 2 and all("--processors 1x1x1 --out" in line for line in tasks)
    fake_tasks()
    assert main(command) == 0                               # collects
    printed = capsys.readouterr().out
    # the stand-in's angles: 30 + seed + 10 mu for seeds 1 and 2
    assert "angle of repose over 2 pile replicas: 34.50 +- 0.50 deg" in printed
    summary = json.loads((out / "summary.json").read_text())
    assert [r["seed"] for r in summary["replicas"]] == [1, 2]
    assert main([*command, "--force"]) == 2
    assert "--slurm with --force would replace the run folder" in capsys.readouterr().err


def test_a_studys_array_tasks_carry_its_processor_grids(fake_tasks, tmp_path, capsys):
    from flexchain_tools.cli import main
    out = tmp_path / "sweep"
    command = ["sweep", "--protocol", "lift", "--preset", "quick", "--chain-length", "12",
               "--replicas", "2", "--np", "1", "--processors", "1x1x1", "rest=1x1x1", "--slurm",
               "--out", str(out)]
    assert main(command) == 0
    assert "submitted 2 heap(s) as SLURM job array" in capsys.readouterr().out
    tasks = (out / "slurm" / "array-1.tasks").read_text().splitlines()
    assert len(tasks) == 2
    assert all("--processors 1x1x1 rest=1x1x1 --out" in line for line in tasks)
    fake_tasks()
    assert main(command) == 0                               # collects
    assert (pd.read_csv(out / "results.csv")["regime"] == "pile").sum() == 2 + 1


NO_CONTROLLER = """#!/bin/sh
echo "{tool}: error: resolve_ctls_from_dns_srv: res_nsearch error: Unknown host" >&2
echo "{tool}: error: fetch_config: DNS SRV lookup failed" >&2
echo "{tool}: error: Could not establish a configuration source" >&2
exit 1
"""


def test_a_sweep_says_in_one_line_that_no_slurm_controller_answered(tmp_path, monkeypatch,
                                                                     capsys):
    """sbatch and squeue of a machine with SLURM's commands but no controller (stand-ins that
    print what sbatch prints then): one line that says so and what to check."""
    from flexchain_tools.cli import main
    tools = tmp_path / "bin"
    tools.mkdir()
    for tool in ("sbatch", "squeue"):
        (tools / tool).write_text(NO_CONTROLLER.format(tool=tool))
        (tools / tool).chmod(0o755)
    monkeypatch.setenv("PATH", f"{tools}:{os.environ['PATH']}")
    assert main(["sweep", "--preset", "quick", "--chain-length", "12", "--replicas", "1",
                 "--np", "1", "--slurm", "--out", str(tmp_path / "sweep")]) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and error.startswith(
        "flexchain sweep: error: no SLURM controller answered sbatch (sbatch: error: "
        "resolve_ctls_from_dns_srv")
    assert "check that slurmctld runs and that this machine's slurm.conf (or $SLURM_CONF) " \
           "names it (`scontrol ping` tells), or leave out --slurm" in error
