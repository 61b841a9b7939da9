"""Every `scripts/flexchain ...` command line in the fenced code blocks of README.md and docs/*.md
is one that the command line accepts, so that the docs cannot drift from the CLI.

A line with [options] or <placeholders> is a synopsis: each option it names must exist for that
command (with the choices it lists). Any other line is an example: the real parser must accept
it as written (nothing runs). Each documented command's --help must work, and every command
must be documented somewhere.
"""
import argparse
import contextlib
import io
import re
import shlex
from dataclasses import dataclass

import pytest

from flexchain_tools.cli import COMMAND_MODULES, build_parser, main
from flexchain_tools.liggghts import REPO_ROOT

DOCS = [REPO_ROOT / "README.md", *sorted((REPO_ROOT / "docs").glob("*.md"))]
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
        for option, values in re.findall(r"(--[\w-]+) ([\w.]+(?:\|[\w.]+)+)", line.text):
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
