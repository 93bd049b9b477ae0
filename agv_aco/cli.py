"""The core `agv-aco` subcommands (planning and experiments); `envs.cli` adds the simulator ones.

Each subcommand lives in ``agv_aco.commands.<name>`` (``add_parser(subparsers)`` sets ``func``).
"""

from __future__ import annotations

import argparse
import importlib
import sys

CORE_COMMANDS = ["plan", "planners", "reproduce"]


def build_parser(extra_commands: list[str] | None = None, extra_package: str = "envs.commands") -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="agv-aco",
        description="Ant colony path planning for AGVs on grid maps: plan, reproduce the paper, "
                    "evaluate paths in a physics simulator.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in CORE_COMMANDS:
        importlib.import_module(f"agv_aco.commands.{name}").add_parser(sub)
    for name in extra_commands or []:
        importlib.import_module(f"{extra_package}.{name}").add_parser(sub)
    return parser


def run(parser: argparse.ArgumentParser, argv: list[str] | None = None) -> int:
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, FileNotFoundError) as exc:
        print(f"agv-aco {args.command}: error: {exc}", file=sys.stderr)
        return 2


def main(argv: list[str] | None = None) -> int:
    """Core commands only (``python -m agv_aco``)."""
    return run(build_parser(), argv)
