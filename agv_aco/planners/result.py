"""PlanResult: the plain value every planner returns, and :func:`make_result` that derives it from a path."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from agv_aco.core.grid import Cell, GridMap
from agv_aco.core.metrics import count_turns, path_length
from agv_aco.plain import jsonable


@dataclass
class PlanResult:
    """Outcome of one planning query.

    ``path`` runs from start to goal as ``(row, col)`` cells (empty when unsuccessful); ``length``
    is in map units (``cell_size``), ``inf`` when unsuccessful; ``reason`` says why a query failed
    (or notes a trivial success); ``stats`` holds at least ``time_s``; ``history`` holds
    per-iteration arrays for iterative planners (ACO) and is empty otherwise.
    """

    success: bool
    path: list[Cell]
    length: float
    turns: int
    planner: str
    reason: str | None = None
    stats: dict[str, Any] = field(default_factory=dict)
    history: dict[str, np.ndarray] = field(default_factory=dict)
    #: footprint-aware plans only: the heading (direction index 0-7, :data:`agv_aco.core.grid.DIRECTION_OFFSETS`)
    #: the AGV has leaving each path cell (the last: arriving), and the indices of the cells where it turns in place
    headings: list[int] | None = None
    turn_points: list[int] | None = None
    #: kinematic plans only (lattice, hybrid-astar): the (N, 3) poses (x, y, yaw) of the continuous motion in the
    #: grid frame (:mod:`agv_aco.core.poses`), and per pose +1 driving forward, -1 reversing, 0 turning in place
    motion: np.ndarray | None = None
    directions: np.ndarray | None = None

    def poses(self, grid: GridMap) -> np.ndarray:
        """(N, 3) poses ``(x, y, yaw)`` in ``grid``'s map frame (metres, radians): the footprint's centre and heading."""
        from agv_aco.core.poses import plan_poses

        return plan_poses(grid, self)

    def to_dict(self, include_history: bool = False) -> dict[str, Any]:
        """JSON-ready dict (numpy values turned into Python ones)."""
        out: dict[str, Any] = {
            "planner": self.planner,
            "success": self.success,
            "length": self.length if np.isfinite(self.length) else None,
            "turns": self.turns,
            "path": [list(c) for c in self.path],
            "reason": self.reason,
            "time_s": self.stats.get("time_s"),
            "stats": jsonable(self.stats),
        }
        if self.headings is not None:
            out["headings"] = list(self.headings)
            out["turn_points"] = list(self.turn_points or [])
        if include_history:
            out["history"] = jsonable(self.history)
        return out


def make_result(grid: GridMap, planner: str, path: list[Cell], stats: dict[str, Any], reason: str | None = None,
                history: dict | None = None) -> PlanResult:
    """A PlanResult with length and turns derived from the path (failure: empty path, inf length)."""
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
