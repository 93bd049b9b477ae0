"""The `agv-aco` console command: the core commands plus the simulator ones (evaluate, train)."""

from __future__ import annotations

import sys

from agv_aco.cli import build_parser, run

#: subcommands that live in ``envs.commands.<name>`` (they need the simulator)
SIM_COMMANDS: list[str] = ["train", "evaluate"]


def main(argv: list[str] | None = None) -> int:
    return run(build_parser(SIM_COMMANDS), argv)


if __name__ == "__main__":
    sys.exit(main())
