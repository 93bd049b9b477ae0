"""Differentiated initial pheromone (eq. 6) and the paper's "sub-optimal path" it is built around.

Sub-optimal path: walk the straight line (8-connected cell line between centres) from the current
point to the goal; at the first obstacle cell b (the breakpoint) search both ways along the obstacle,
across the line's main direction (up/down when the line runs mostly sideways, left/right when it runs
mostly up or down), counting obstacle cells until a free cell; take the side with fewer (a tie goes to
the side nearer the goal); continue from that free cell. The path is the polyline of
start, [last free cell before b, free cell found]..., goal. It fails when both searches leave the
map or a detour cell repeats (a cycle); eq. 6 then falls back to its clear-line form and says so.
In eq. 6, min_m d_jm is the exact distance from j's centre to that polyline, m the nearest point on
it, d_me the straight distance from m to the goal and the numerator's d_sm + d_mn + d_ne the
polyline's length L_sub.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from agv_aco.core.geometry import line_cells, nearest_on_polyline
from agv_aco.core.grid import Cell, GridMap
from agv_aco.core.metrics import path_length
from agv_aco.core.moves import neighbour_table


@dataclass
class SubOptimalPath:
    """The result of the sub-optimal path procedure: its vertices (cells), length, and why it failed."""

    vertices: list[Cell]
    length: float
    ok: bool
    reason: str = ""
    breakpoints: list[Cell] = field(default_factory=list)


def _search(grid: GridMap, b: Cell, step: tuple[int, int]) -> tuple[int, Cell] | None:
    """Count obstacle cells from ``b`` along ``step`` until a free cell; None when it leaves the map."""
    r, c = b
    count = 0
    while grid.in_bounds((r, c)):
        if not grid.occupancy[r, c]:
            return count, (r, c)
        count += 1
        r, c = r + step[0], c + step[1]
    return None


def line_is_clear(grid: GridMap, start: Cell, goal: Cell) -> bool:
    """True when no cell of the line from ``start`` to ``goal`` is an obstacle."""
    return not any(grid.occupancy[r, c] for r, c in line_cells(start, goal))


def suboptimal_path(grid: GridMap, start: Cell, goal: Cell, max_breaks: int | None = None) -> SubOptimalPath:
    """The paper's sub-optimal path from ``start`` to ``goal`` (see the module docstring)."""
    max_breaks = 2 * (grid.height + grid.width) if max_breaks is None else max_breaks
    vertices: list[Cell] = [tuple(start)]
    breakpoints: list[Cell] = []
    seen: set[Cell] = {tuple(start)}
    cur = tuple(start)
    for _ in range(max_breaks):
        cells = line_cells(cur, goal)
        hit = next((n for n, (r, c) in enumerate(cells) if grid.occupancy[r, c]), None)
        if hit is None:
            vertices.append(tuple(goal))
            return SubOptimalPath(vertices, path_length(vertices, grid.cell_size), True, "", breakpoints)
        b, f = cells[hit], cells[hit - 1]
        breakpoints.append(b)
        dr, dc = goal[0] - cur[0], goal[1] - cur[1]
        steps = [(-1, 0), (1, 0)] if abs(dc) >= abs(dr) else [(0, -1), (0, 1)]
        found = [s for s in (_search(grid, b, st) for st in steps) if s is not None]
        if not found:
            return SubOptimalPath(vertices, np.inf, False, f"both searches from breakpoint {b} leave the map")
        found.sort(key=lambda s: (s[0], np.hypot(s[1][0] - goal[0], s[1][1] - goal[1])))
        nxt = found[0][1]
        if nxt in seen:
            return SubOptimalPath(vertices, np.inf, False, f"detour cell {nxt} repeats (a cycle)")
        seen.add(nxt)
        if f != vertices[-1]:
            vertices.append(f)
        vertices.append(nxt)
        cur = nxt
    return SubOptimalPath(vertices, np.inf, False, f"more than {max_breaks} breakpoints")


def initial_pheromone(grid: GridMap, d: np.ndarray, start: Cell, goal: Cell, sigma: float) -> tuple[np.ndarray, dict]:
    """Eq. 6 for every allowed edge of ``d``: tau0 (H*W x 8) and a dict saying which form was used."""
    nb = neighbour_table(grid)
    allowed = np.isfinite(d)
    rows, cols = np.divmod(np.arange(grid.n_cells), grid.width)
    xy = np.column_stack(((cols + 0.5) * grid.cell_size, (grid.height - rows - 0.5) * grid.cell_size))
    s_xy, e_xy = np.array(grid.centre(start)), np.array(grid.centre(goal))
    d_si = np.hypot(*(xy - s_xy).T)[:, None]
    j = np.where(nb >= 0, nb, 0)
    d_ij = np.where(allowed, d, 1.0)
    d_je = np.hypot(*(xy - e_xy).T)
    d_se = float(np.hypot(*(s_xy - e_xy)))
    info: dict = {"init_mode": "line", "init_fallback": False, "suboptimal_length": None, "suboptimal_vertices": []}
    sub = None
    if not line_is_clear(grid, start, goal):
        sub = suboptimal_path(grid, start, goal)
        if sub.ok:
            info.update(init_mode="suboptimal", suboptimal_length=sub.length, suboptimal_vertices=sub.vertices)
        else:
            info.update(init_mode="fallback", init_fallback=True, init_fallback_reason=sub.reason)
            sub = None
    if sub is None:
        tau = sigma * d_se / (d_si + d_ij + d_je[j])
    else:
        d_jm, m_xy = nearest_on_polyline(xy, np.ascontiguousarray(grid.centres(sub.vertices)))
        d_me = np.hypot(*(m_xy - e_xy).T)
        tau = sigma * sub.length / (d_si + d_ij + d_jm[j] + d_me[j])
    return np.where(allowed, tau, 0.0), info
