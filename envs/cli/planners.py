"""`agv-aco planners`: list the registered planners and their options."""

from __future__ import annotations

import argparse

from agv_aco.planners import planner_info, planner_names
from agv_aco.validate import field_docs


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``agv-aco planners``."""
    p = sub.add_parser("planners", help="list planners and their options",
                       description="List every registered planner with its options and defaults.")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Print every planner, its options, their defaults and what they do."""
    for name in planner_names():
        info = planner_info(name)
        docs = field_docs(type(info.config))
        print(f"{name}: {info.description}")
        for key, value in info.defaults.items():
            print(f"    {key} = {value!r}" + (f"  # {docs[key]}" if docs.get(key) else ""))
    return 0
