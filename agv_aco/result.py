"""PlanResult: the plain value every planner returns."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from agv_aco.grid import Cell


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
            "stats": {k: _plain(v) for k, v in self.stats.items()},
        }
        if include_history:
            out["history"] = {k: _plain(v) for k, v in self.history.items()}
        return out


def _plain(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return [_plain(x) for x in v.tolist()]
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and not np.isfinite(v):
        return None
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    return v
