"""The planner registry and the one entry point ``plan(grid, start, goal, planner=..., **options)``."""

from __future__ import annotations

import inspect
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from agv_aco.grid import Cell, GridMap
from agv_aco.metrics import count_turns, path_length
from agv_aco.result import PlanResult


@dataclass(frozen=True)
class PlannerInfo:
    """A registered planner: its function, whether it takes a seed, its options and their defaults."""

    name: str
    func: Callable[..., PlanResult]
    seeded: bool
    defaults: dict[str, Any]
    description: str
    fixed: dict[str, Any]


_REGISTRY: dict[str, PlannerInfo] = {}


def register_planner(name: str, func: Callable[..., PlanResult], *, description: str = "",
                     seeded: bool = False, **fixed: Any) -> None:
    """Register ``func(grid, start, goal, [seed=...,] **options)`` under ``name``.

    ``fixed`` options are bound for this name (a variant); the remaining keyword-only parameters of
    ``func`` are the user's options. Registering a name again replaces it.
    """
    sig = inspect.signature(func)
    defaults = {
        p.name: p.default for p in sig.parameters.values()
        if p.kind is p.KEYWORD_ONLY and p.name != "seed" and p.name not in fixed
    }
    doc = description or (inspect.getdoc(func) or "").split("\n")[0]
    _REGISTRY[name] = PlannerInfo(name, func, seeded, defaults, doc, dict(fixed))


def planner_names() -> list[str]:
    return sorted(_REGISTRY)


def planner_info(name: str) -> PlannerInfo:
    if name not in _REGISTRY:
        raise ValueError(f"unknown planner {name!r}; choose one of {', '.join(planner_names())}")
    return _REGISTRY[name]


def make_result(grid: GridMap, planner: str, path: list[Cell], stats: dict[str, Any], reason: str | None = None,
                history: dict | None = None) -> PlanResult:
    """Build a PlanResult, deriving length and turns from the path (failure: empty path, inf length)."""
    success = len(path) > 0
    return PlanResult(
        success=success,
        path=list(path),
        length=path_length(path, grid.cell_size) if success else float("inf"),
        turns=count_turns(path) if success else 0,
        planner=planner,
        reason=reason,
        stats=stats,
        history=history or {},
    )


def plan(grid: GridMap | str, start: Cell, goal: Cell, planner: str = "astar", seed: int | None = None,
         **options: Any) -> PlanResult:
    """Plan a path from ``start`` to ``goal`` (``(row, col)`` cells) with a registered planner.

    Raises ValueError for a start or goal off the map or on an obstacle, an unknown planner or
    option, or an option out of range. An unreachable goal is a result with ``success=False``.
    """
    if not isinstance(grid, GridMap):
        from agv_aco.maps import load_map

        grid = load_map(grid)
    info = planner_info(planner)
    unknown = sorted(set(options) - set(info.defaults))
    if unknown:
        allowed = ", ".join(sorted(info.defaults)) or "none"
        raise ValueError(f"planner {planner!r} has no option {unknown[0]!r}; its options are: {allowed}")
    start = grid.check_cell(start, "start")
    goal = grid.check_cell(goal, "goal")
    if start == goal:
        return PlanResult(True, [start], 0.0, 0, planner, reason="start equals goal: the path is the start cell",
                          stats={"time_s": 0.0})
    kwargs = {**info.fixed, **options}
    if info.seeded:
        kwargs["seed"] = seed
    t0 = time.perf_counter()
    result = info.func(grid, start, goal, **kwargs)
    result.planner = planner
    result.stats.setdefault("time_s", time.perf_counter() - t0)
    return result
