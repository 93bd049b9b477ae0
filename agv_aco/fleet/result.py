"""FleetResult: the plain value every fleet solver returns.

Path convention: per agent one ``(row, col)`` cell per time step from t=0 (its start) up to and including
the first step T_i after which it stays at its goal forever (an agent that starts at its goal and never
leaves has the path ``[goal]``); beyond the end of its path an agent is at its goal.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from agv_aco.core.grid import Cell
from agv_aco.plain import jsonable


@dataclass
class FleetResult:
    """Outcome of one fleet query: ``paths`` per agent (empty lists when unsuccessful), ``reason`` why not, ``stats``."""

    success: bool
    solver: str
    paths: list[list[Cell]]
    reason: str = ""
    stats: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict; cells become ``[row, col]`` lists."""
        return {"success": self.success, "solver": self.solver, "reason": self.reason,
                "paths": [[[int(r), int(c)] for r, c in p] for p in self.paths], "stats": jsonable(self.stats)}


def trim_paths(paths: list[list[Cell]], goals: tuple[Cell, ...] | list[Cell]) -> list[list[Cell]]:
    """Each path cut after the first step from which it stays at its goal (the convention above)."""
    out = []
    for p, g in zip(paths, goals, strict=True):
        end = len(p)
        while end > 1 and p[end - 1] == g and p[end - 2] == g:
            end -= 1
        out.append([(int(r), int(c)) for r, c in p[:end]])
    return out
