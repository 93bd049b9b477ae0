"""README.md's examples work: each ```python block runs, and each `agv-aco` command names real subcommands and flags.

A Python block runs in a fresh interpreter in the repository root (matplotlib's Agg backend), so it
may rely on nothing but itself. A command line in a ```bash or ```text block is checked against the
parser of ``envs.cli`` without running it: the subcommand and every ``--flag`` must exist, and a
``bash`` line (a real command, not a usage line) must parse.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import re
import shlex
import subprocess
import sys

import pytest
from helpers import ROOT

from envs.cli import build_parser

README = ROOT / "README.md"
FENCE = re.compile(r"^```(\w*)\n(.*?)^```", re.M | re.S)
FLAG = re.compile(r"(?<![\w-])(--?[A-Za-z][\w-]*)")


def blocks(lang: str) -> list[tuple[int, str]]:
    """(line number, text) of every fenced block of README.md in ``lang``."""
    text = README.read_text()
    return [(text.count("\n", 0, m.start()) + 1, m.group(2)) for m in FENCE.finditer(text) if m.group(1) == lang]


def commands() -> list[tuple[str, int, str]]:
    """(block language, line number, command) of each ``agv-aco ...`` command in the bash and text blocks."""
    out = []
    for lang in ("bash", "text"):
        for start, body in blocks(lang):
            for i, line in enumerate(body.splitlines(), start + 1):
                for part in line.split("&&"):
                    part = part.split("#", 1)[0].strip()
                    if part.startswith("agv-aco ") or part == "agv-aco":
                        out.append((lang, i, part))
    return out


PYTHON_BLOCKS = blocks("python")
COMMANDS = commands()


def test_the_readme_has_examples() -> None:
    assert len(PYTHON_BLOCKS) >= 2 and len(COMMANDS) >= 8, (len(PYTHON_BLOCKS), len(COMMANDS))


@pytest.mark.parametrize(("line", "code"), PYTHON_BLOCKS, ids=[f"line{n}" for n, _ in PYTHON_BLOCKS])
def test_python_block_runs(line: int, code: str) -> None:
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONHASHSEED="0")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, f"README.md line {line}: the block fails:\n{out.stderr[-3000:]}"


def command_problems(command: str, parse: bool) -> list[str]:
    """What is wrong with one ``agv-aco ...`` line: an unknown subcommand or flag, or (``parse``) an argparse error."""
    parser = build_parser()
    choices = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices
    words = command.split()[1:]
    name = next((w for w in words if not w.startswith("-")), None)
    if name not in choices:
        return [f"{name!r} is no subcommand of agv-aco ({', '.join(choices)})"]
    command_parser = choices[name]
    nested = next((a for a in command_parser._actions if isinstance(a, argparse._SubParsersAction)), None)
    if nested is not None:  # `agv-aco fleet plan ...`: the flags belong to the nested subcommand
        second = next((w for w in words[words.index(name) + 1:] if not w.startswith("-")), None)
        if second not in nested.choices:
            return [f"{second!r} is no subcommand of agv-aco {name} ({', '.join(nested.choices)})"]
        command_parser, name = nested.choices[second], f"{name} {second}"
    known = set(command_parser._option_string_actions) | set(parser._option_string_actions)
    problems = [f"agv-aco {name} has no {f}" for f in FLAG.findall(" ".join(words)) if f not in known]
    if parse and not problems:
        try:
            with contextlib.redirect_stderr(io.StringIO()) as err:
                parser.parse_args(shlex.split(command)[1:])
        except SystemExit:
            problems.append(f"does not parse: {err.getvalue().strip().splitlines()[-1]}")
    return problems


@pytest.mark.parametrize(("lang", "line", "command"), COMMANDS, ids=[f"{lang}-line{n}" for lang, n, _ in COMMANDS])
def test_command_names_real_subcommand_and_flags(lang: str, line: int, command: str) -> None:
    problems = command_problems(command, parse=lang == "bash")  # a bash line is a real command, a text line usage
    assert not problems, f"README.md line {line}: `{command}`: " + "; ".join(problems)


def test_command_check_catches_mistakes() -> None:
    assert command_problems("agv-aco plan default --json --plot p.png", parse=True) == []
    assert command_problems("agv-aco plan default --jsn", parse=True) == ["agv-aco plan has no --jsn"]
    assert command_problems("agv-aco plot default", parse=False)[0].startswith("'plot' is no subcommand")
    assert command_problems("agv-aco evaluate --workers two", parse=True)[0].startswith("does not parse")
    assert command_problems("agv-aco fleet plan default --agents 2 --jsn", parse=False) == ["agv-aco fleet plan has no --jsn"]
    assert command_problems("agv-aco fleet plot default", parse=False)[0].startswith("'plot' is no subcommand of agv-aco fleet")
    assert FLAG.findall("plan MAP [--start R,C] [-o KEY=VALUE ...] --obs waypoints|goal maps/a-24x24.map") == \
        ["--start", "-o", "--obs"]
