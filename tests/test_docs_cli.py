"""Every `scripts/flexchain ...` command line in the fenced code blocks of README.md,
BENCHMARKS.md and docs/*.md is one that the command line accepts, so that the docs cannot drift
from the CLI.

A line with [options] or <placeholders> is a synopsis: each option it names must exist for that
command (with the choices it lists). Any other line is an example: the real parser must accept
it as written. Each documented command's --help must work, and every command must be documented
somewhere.

The `heap` and `sweep` lines, in code blocks and in inline code, are also run as far as they can
run without LIGGGHTS: with `--prepare-only` into a temporary folder (it builds the chains, the
meshes and deck.vars of the heap, or of each case's first replica of the sweep), so that a case
the code refuses fails here. A line with a placeholder (`<...>`, `...`) is skipped, with the
reason.
"""
import argparse
import contextlib
import io
import re
import shlex
from dataclasses import dataclass

import pytest

from flexchain_tools.cli import COMMAND_MODULES, build_parser, main
from flexchain_tools.running.liggghts import REPO_ROOT

DOCS = [REPO_ROOT / "README.md", REPO_ROOT / "BENCHMARKS.md",
        *sorted((REPO_ROOT / "docs").glob("*.md"))]
PROGRAM = "scripts/flexchain "


@dataclass
class DocLine:
    path: str
    number: int
    text: str

    @property
    def synopsis(self) -> bool:
        return "[" in self.text or "<" in self.text

    def __str__(self):
        return f"{self.path}:{self.number}: {self.text}"


def documented_lines() -> list:
    """The command lines in the fenced blocks, continuations joined: a line ending in a
    backslash, or an indented line of [options] under a synopsis."""
    found = []
    for path in DOCS:
        in_block, current = False, None
        for number, line in enumerate(path.read_text().splitlines(), start=1):
            if line.lstrip().startswith("```"):
                in_block, current = not in_block, None
                continue
            if not in_block:
                continue
            if current and (current.text.endswith("\\")
                            or (line[:1].isspace() and line.strip().startswith("["))):
                current.text = current.text.rstrip("\\").rstrip() + " " + line.strip()
                continue
            current = None
            start = line.find(PROGRAM)
            if start >= 0:
                current = DocLine(str(path.relative_to(REPO_ROOT)), number, line[start:].strip())
                found.append(current)
    for line in found:
        line.text = line.text.split(" #", 1)[0].strip()        # a trailing comment
        if not line.synopsis:                                  # a shell line: only the command
            line.text = re.split(r"\s(?:\||&&|;|>|2>)\s", line.text)[0].strip()
    return found


LINES = documented_lines()


def subparsers() -> dict:
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return action.choices


def test_the_docs_show_command_lines_and_every_command():
    assert len(LINES) >= 10, [str(line) for line in LINES]
    shown = {line.text.split()[1] for line in LINES}
    commands = set(subparsers())
    assert len(commands) == len(COMMAND_MODULES)
    assert commands <= shown, f"commands no doc shows in a code block: {commands - shown}"


@pytest.mark.parametrize("line", LINES, ids=[f"{line.path}:{line.number}" for line in LINES])
def test_a_documented_command_line_is_accepted(line):
    command = line.text.split()[1]
    parsers = subparsers()
    assert command in parsers, f"{line}: no command {command!r} (there are {sorted(parsers)})"
    parser = parsers[command]
    if line.synopsis:
        known = {option: action for action in parser._actions for option in action.option_strings}
        for option in re.findall(r"(?<![\w-])(--?[A-Za-z][\w-]*)", line.text):
            assert option in known, f"{line}: `{command}` has no option {option}"
        for option, values in re.findall(r"(--[\w-]+) ([\w.-]+(?:\|[\w.-]+)+)", line.text):
            choices = known[option].choices
            assert choices is None or set(values.split("|")) <= set(choices), \
                f"{line}: {option} takes {sorted(choices)}"
        return
    argv = shlex.split(line.text)[1:]
    stderr = io.StringIO()
    try:
        with contextlib.redirect_stderr(stderr):
            args, extra = build_parser().parse_known_args(argv)
    except SystemExit as refused:
        pytest.fail(f"{line}: refused ({refused.code}): {stderr.getvalue().strip()}")
    assert not extra or getattr(args, "accepts_extra", False), f"{line}: unknown {extra}"
    assert args.command == command


@pytest.mark.parametrize("command", sorted({line.text.split()[1] for line in LINES}))
def test_help_of_each_documented_command(command):
    out = io.StringIO()
    with contextlib.redirect_stdout(out), pytest.raises(SystemExit) as done:
        main([command, "--help"])
    assert done.value.code == 0
    assert out.getvalue().startswith(f"usage: scripts/flexchain {command}")


# --- the heap and sweep lines, run as far as they run without LIGGGHTS ----------------------

RUN_COMMANDS = ("heap", "sweep")
PLACEHOLDER = re.compile(r"<[^<>]*>|\.\.\.|\[")
INLINE = re.compile(r"`(" + re.escape(PROGRAM) + r"(?:" + "|".join(RUN_COMMANDS) + r")\b[^`]*)`")
# Options that choose where and how a folder is written, not the case: the test writes into a
# fresh temporary folder. `--replicas` is left out of a heap line because --prepare-only
# prepares one run folder, and replicas differ only in their seed.
WHERE = {"--out": 1, "--force": 0, "--resume": 0, "--replicas": 1, "--prepare-only": 0}

def inline_lines() -> list:
    """The heap and sweep command lines in inline code outside the fenced blocks (a span may
    wrap over lines)."""
    found = []
    for path in DOCS:
        lines = path.read_text().splitlines()
        in_block = False
        for index, line in enumerate(lines):
            fence = line.lstrip().startswith("```")
            if fence or in_block:
                lines[index] = ""
            if fence:
                in_block = not in_block
        text = "\n".join(lines)
        for match in INLINE.finditer(text):
            found.append(DocLine(str(path.relative_to(REPO_ROOT)),
                                 text.count("\n", 0, match.start()) + 1,
                                 " ".join(match.group(1).split())))
    return found


def run_lines() -> list:
    """Each distinct heap or sweep line of the docs, at its first place."""
    lines, seen = [], set()
    for line in LINES + inline_lines():
        if line.text.split()[1] in RUN_COMMANDS and line.text not in seen:
            seen.add(line.text)
            lines.append(line)
    return lines


RUN_LINES = run_lines()


def without_where(argv: list) -> list:
    kept, skip = [], 0
    for arg in argv:
        if skip:
            skip -= 1
            continue
        option = arg.split("=", 1)[0]
        if option in WHERE:
            skip = WHERE[option] if "=" not in arg else 0
            continue
        kept.append(arg)
    return kept


def run_main(argv) -> tuple:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as refused:
            code = refused.code
    return code, out.getvalue() + err.getvalue()


def test_the_docs_show_heap_and_sweep_lines_to_run():
    shown = {line.text.split()[1] for line in RUN_LINES if not PLACEHOLDER.search(line.text)}
    assert shown == set(RUN_COMMANDS), [str(line) for line in RUN_LINES]


@pytest.mark.parametrize("line", RUN_LINES, ids=[f"{line.path}:{line.number}" for line in RUN_LINES])
def test_a_documented_heap_or_sweep_line_runs_as_far_as_it_can(line, tmp_path):
    placeholder = PLACEHOLDER.search(line.text)
    if placeholder:
        pytest.skip(f"{line}: a placeholder ({placeholder.group(0)!r}), nothing to run")
    command, *argv = shlex.split(line.text)[1:]
    out = tmp_path / "run"
    code, output = run_main([command, *without_where(argv), "--out", str(out), "--prepare-only"])
    assert code == 0, f"{line}: refused with --prepare-only (exit {code}):\n{output}"
    assert out.is_dir(), f"{line}: --prepare-only wrote no {out}"
