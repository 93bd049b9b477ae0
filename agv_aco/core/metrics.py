"""Path metrics: length, turning times, validity under a rule set, clearance from obstacles."""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from agv_aco.core.grid import Cell, GridMap, direction_label
from agv_aco.core.moves import step_matrix


def path_length(path: list[Cell], cell_size: float = 1.0) -> float:
    """Sum of the Euclidean lengths of the path's steps between cell centres."""
    if len(path) < 2:
        return 0.0
    p = np.asarray(path, dtype=float)
    return float(np.sum(np.hypot(*np.diff(p, axis=0).T)) * cell_size)


def count_turns(path: list[Cell]) -> int:
    """Turning times: how often the step direction changes along the path."""
    if len(path) < 3:
        return 0
    steps = np.diff(np.asarray(path, dtype=np.int64), axis=0)
    return int(np.sum(np.any(steps[1:] != steps[:-1], axis=1)))


def path_problems(grid: GridMap, path: list[Cell], corner_cutting: bool = False, moves: np.ndarray | None = None) -> list[str]:
    """Everything wrong with ``path`` under the rules (empty list = valid).

    Checks that each cell is on the map and free, that consecutive cells are 8-neighbours, and
    that each step is allowed by ``moves`` (default: the step matrix with the given corner rule).
    """
    problems: list[str] = []
    d = step_matrix(grid, corner_cutting) if moves is None else moves
    for n, cell in enumerate(path):
        if not grid.in_bounds(cell):
            problems.append(f"cell {n} {tuple(cell)} is off the map")
        elif not grid.is_free(cell):
            problems.append(f"cell {n} {tuple(cell)} is an obstacle")
    if problems:
        return problems
    for n in range(len(path) - 1):
        (r0, c0), (r1, c1) = path[n], path[n + 1]
        dr, dc = r1 - r0, c1 - c0
        if max(abs(dr), abs(dc)) != 1:
            problems.append(f"step {n}: {tuple(path[n])} -> {tuple(path[n + 1])} is not a move to a neighbour")
            continue
        k = direction_label(dr, dc) - 1
        if not np.isfinite(d[grid.index(path[n]), k]):
            problems.append(f"step {n}: {tuple(path[n])} -> {tuple(path[n + 1])} is not allowed by the move rules")
    return problems


def is_valid_path(grid: GridMap, path: list[Cell], start: Cell | None = None, goal: Cell | None = None,
                  corner_cutting: bool = False) -> bool:
    """True when the path obeys the rules and (if given) runs from ``start`` to ``goal``."""
    if not path:
        return False
    if start is not None and tuple(path[0]) != tuple(start):
        return False
    if goal is not None and tuple(path[-1]) != tuple(goal):
        return False
    return not path_problems(grid, path, corner_cutting)


@numba.njit(cache=True)
def _point_clearance(occ: np.ndarray, l: float, x: float, y: float, walls: bool) -> float:
    """Distance from (x, y) (paper frame) to the nearest obstacle square or, if walls, map edge."""
    h, w = occ.shape
    best = np.inf
    if walls:
        best = min(x, w * l - x, y, h * l - y)
    col = int(np.floor(x / l))
    row = int(h - 1 - np.floor(y / l))
    radius = 0
    max_r = max(h, w)
    while radius <= max_r:
        # a square at ring `radius` is at least (radius - 1) * l away
        if (radius - 1) * l >= best:
            break
        for r in range(row - radius, row + radius + 1):
            if r < 0 or r >= h:
                continue
            for c in range(col - radius, col + radius + 1):
                if c < 0 or c >= w:
                    continue
                if max(abs(r - row), abs(c - col)) != radius or not occ[r, c]:
                    continue
                x0, x1 = c * l, (c + 1) * l
                y0, y1 = (h - 1 - r) * l, (h - r) * l
                dx = max(x0 - x, 0.0, x - x1)
                dy = max(y0 - y, 0.0, y - y1)
                dist = np.sqrt(dx * dx + dy * dy)
                if dist < best:
                    best = dist
        radius += 1
    return best


@numba.njit(cache=True)
def _polyline_clearance(occ: np.ndarray, l: float, pts: np.ndarray, samples_per_cell: int, walls: bool) -> np.ndarray:
    n = pts.shape[0]
    if n == 1:
        out = np.empty(1)
        out[0] = _point_clearance(occ, l, pts[0, 0], pts[0, 1], walls)
        return out
    total = 0
    for s in range(n - 1):
        seg = np.hypot(pts[s + 1, 0] - pts[s, 0], pts[s + 1, 1] - pts[s, 1])
        total += max(1, int(np.ceil(seg / l * samples_per_cell)))
    out = np.empty(total + 1)
    k = 0
    for s in range(n - 1):
        seg = np.hypot(pts[s + 1, 0] - pts[s, 0], pts[s + 1, 1] - pts[s, 1])
        m = max(1, int(np.ceil(seg / l * samples_per_cell)))
        for t in range(m):
            f = t / m
            x = pts[s, 0] + f * (pts[s + 1, 0] - pts[s, 0])
            y = pts[s, 1] + f * (pts[s + 1, 1] - pts[s, 1])
            out[k] = _point_clearance(occ, l, x, y, walls)
            k += 1
    out[k] = _point_clearance(occ, l, pts[n - 1, 0], pts[n - 1, 1], walls)
    return out


@dataclass(frozen=True)
class Clearance:
    """Distance (map units) from the path's centre line to the nearest obstacle."""

    minimum: float
    mean: float


def clearance_profile(grid: GridMap, points: np.ndarray, samples_per_cell: int = 8, walls: bool = True) -> np.ndarray:
    """Clearance at points sampled along a polyline of (x, y) points in the paper's frame."""
    pts = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 2)
    if len(pts) == 0:
        return np.zeros(0)
    return _polyline_clearance(grid.occupancy, grid.cell_size, pts, int(samples_per_cell), bool(walls))


def path_clearance(grid: GridMap, path: list[Cell], samples_per_cell: int = 8, walls: bool = True) -> Clearance:
    """Minimum and mean clearance of the straight segments joining the path's cell centres.

    Obstacles are the blocked cells' squares and, with ``walls``, the map's outer edge. A path
    that cuts an obstacle corner has minimum clearance 0.
    """
    prof = clearance_profile(grid, grid.centres(path), samples_per_cell, walls)
    if len(prof) == 0:
        return Clearance(float("nan"), float("nan"))
    return Clearance(float(prof.min()), float(prof.mean()))
