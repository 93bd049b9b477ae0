"""The planner registry and the one entry point ``plan(grid, start, goal, planner=..., **options)``.

Each planner registers a function ``run(grid, start, goal, config, seed) -> PlanResult``, a base
config: a frozen dataclass whose fields are the planner's options, with their defaults and
validation rules (:mod:`agv_aco.validate`), and optionally ``check_limits(config, grid)``, which
estimates the run's work and memory and raises ValueError above the config's limits (default: no
limits). Options given to :func:`plan` replace fields of that base, so a typo in a name or a value is
refused before any work, naming the option; :func:`plan` checks the limits before the run, and a sweep
calls :meth:`PlannerInfo.check_limits` on every map before its first run.
"""

from __future__ import annotations

import dataclasses
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from agv_aco.core.footprint import Footprint, footprint_path_problems
from agv_aco.core.footprint_options import footprint_of
from agv_aco.core.grid import Cell, GridMap, direction_label
from agv_aco.maps.catalog import resolve_map
from agv_aco.planners.result import PlanResult
from agv_aco.specs import parse_spec
from agv_aco.validate import Configured, check_seed

PlannerRun = Callable[[GridMap, Cell, Cell, Any, Any], PlanResult]
PlannerLimits = Callable[[Any, GridMap], None]


@dataclass(frozen=True)
class PlannerInfo(Configured):
    """A registered planner: its function, its base config (options and defaults), whether it takes a seed, and its
    limits check (None: no limits)."""

    name: str
    run: PlannerRun
    config: Any
    seeded: bool
    description: str
    limits: PlannerLimits | None = None
    KIND = "planner"

    def check_limits(self, config: Any, grid: GridMap) -> None:
        """Raise ValueError when a run of ``config`` on ``grid`` would exceed the planner's work or memory limits."""
        if self.limits is not None:
            self.limits(config, grid)


_REGISTRY: dict[str, PlannerInfo] = {}


def register_planner(name: str, run: PlannerRun, config: Any, *, description: str = "", seeded: bool = False,
                     check_limits: PlannerLimits | None = None) -> None:
    """Register ``run(grid, start, goal, config, seed)`` under ``name`` with ``config`` as its defaults (replaces a name);
    ``check_limits(config, grid)`` raises ValueError for a run above the planner's limits (None: no limits)."""
    if not dataclasses.is_dataclass(config) or isinstance(config, type):
        raise ValueError(f"planner {name!r}: config must be a dataclass instance, got {config!r}")
    if check_limits is not None and not callable(check_limits):
        raise ValueError(f"planner {name!r}: check_limits must be a callable (config, grid) -> None, got {check_limits!r}")
    _REGISTRY[name] = PlannerInfo(name, run, config, seeded, description, check_limits)


def planner_names() -> list[str]:
    """Every registered planner name, sorted."""
    return sorted(_REGISTRY)


def planner_info(name: str) -> PlannerInfo:
    """The registered planner ``name``; an unknown name lists the known ones."""
    if not isinstance(name, str) or name not in _REGISTRY:
        raise ValueError(f"unknown planner {name!r}; choose one of {', '.join(planner_names())}")
    return _REGISTRY[name]


def parse_planner_spec(spec: str) -> tuple[str, dict[str, Any]]:
    """``"aco-improved:ants=80"`` -> ``("aco-improved", {"ants": 80})``: the name checked, the values typed and checked."""
    name, texts = parse_spec(spec)
    return name, planner_info(name).spec_options(spec, texts)


def plan(grid: GridMap | str | os.PathLike, start: Cell, goal: Cell, planner: str = "astar", seed: Any = None,
         **options: Any) -> PlanResult:
    """Plan a path from ``start`` to ``goal`` (``(row, col)`` cells) with a registered planner.

    ``grid`` is a GridMap, a map file path or ``"default"``. Raises ValueError for a start or goal
    that is not a pair of integers, off the map or on an obstacle, an unknown planner or option, an
    option out of range, a bad seed or a run above the planner's limits (:meth:`PlannerInfo.check_limits`).
    An unreachable goal is a result with ``success=False``.
    """
    if not isinstance(grid, GridMap):
        grid = resolve_map(grid)
    info = planner_info(planner)
    seed = check_seed("seed", seed)
    config = info.configure(options)
    start = grid.check_cell(start, "start")
    goal = grid.check_cell(goal, "goal")
    info.check_limits(config, grid)
    if start == goal:
        return PlanResult(True, [start], 0.0, 0, planner, reason="start equals goal: the path is the start cell",
                          stats={"time_s": 0.0})
    t0 = time.perf_counter()
    result = info.run(grid, start, goal, config, seed if info.seeded else None)
    result.planner = planner
    footprint = footprint_of(config)
    if footprint is not None and result.success and result.headings is None:
        result = _check_footprint(grid, result, footprint)
    result.stats.setdefault("time_s", time.perf_counter() - t0)
    return result


def _check_footprint(grid: GridMap, result: PlanResult, fp: Footprint) -> PlanResult:
    """A planner that took the ``footprint`` option but planned for a point: keep its path only if it is safe."""
    headings = [direction_label(b[0] - a[0], b[1] - a[1]) - 1 for a, b in zip(result.path[:-1], result.path[1:], strict=True)]
    headings.append(headings[-1] if headings else 0)
    problems = footprint_path_problems(grid, fp, result.path, headings)
    if problems:
        return PlanResult(False, [], float("inf"), 0, result.planner, stats=result.stats, history=result.history,
                          reason=f"planner {result.planner!r} does not plan for the footprint and its path is not safe "
                                 f"for the {fp.describe()}: {problems[0]}")
    result.headings = headings
    result.turn_points = [i for i in range(1, len(headings) - 1) if headings[i] != headings[i - 1]]
    result.stats["footprint_checked_after"] = True
    return result


#: the map :func:`warm_up` plans on: small enough to cost nothing once the kernels are loaded
_WARM_GRID = GridMap(np.zeros((4, 4), dtype=bool))


def warm_up(planner: str = "astar", **options: Any) -> None:
    """Plan once on an empty 4x4 map with these options, so numba's kernels are loaded (or compiled) before a
    timed run: the first call in a process pays for loading the cached kernels, not for planning."""
    plan(_WARM_GRID, (0, 0), (3, 3), planner=planner, seed=0, **options)
