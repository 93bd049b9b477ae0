"""`agv-aco planners`: list the registered planners and their options."""

from __future__ import annotations

from agv_aco.planners import planner_info, planner_names


def add_parser(sub) -> None:
    p = sub.add_parser("planners", help="list planners and their options",
                       description="List every registered planner with its options and defaults.")
    p.set_defaults(func=run)


def run(args) -> int:
    for name in planner_names():
        info = planner_info(name)
        print(f"{name}: {info.description}")
        for key, value in info.defaults.items():
            print(f"    {key} = {value!r}")
    return 0
