"""The sliding window (the paper's future work) and global replanning, both on the map with the sensed obstacles marked.

:func:`mark_obstacles` marks the cells a sensed moving obstacle (within ``sense_range`` of the AGV)
covers now or within ``predict`` seconds at its current velocity, inflated by ``inflate`` metres.

:func:`window_path` replans with the global planner on a ``size x size`` window of the map around
the AGV's cell: from the AGV's cell to the last cell of the global path still inside the window (or
the last unmarked one before it), then joined to the global path beyond. It returns None while no
marked cell lies on the global path inside the window: the AGV then follows the global path as is.
"""

from __future__ import annotations

import math

import numpy as np

from agv_aco.core.grid import Cell, GridMap
from agv_aco.planners import plan


def mark_obstacles(grid: GridMap, obst: np.ndarray, vel: np.ndarray, x: float, y: float, sense_range: float,
                   predict: float, inflate: float) -> np.ndarray:
    """(H, W) bool: cells within ``inflate`` + an obstacle's bounding radius of its sweep over the next ``predict`` s."""
    h, w = grid.shape
    l = grid.cell_size
    marked = np.zeros((h, w), dtype=bool)
    for m in range(len(obst)):
        ox, oy, kind, a, b = obst[m, :5]
        if math.hypot(ox - x, oy - y) > sense_range:
            continue
        rad = a if kind == 0 else math.hypot(a, b)
        ex, ey = ox + vel[m, 0] * predict, oy + vel[m, 1] * predict
        reach = rad + inflate + math.hypot(ex - ox, ey - oy)
        c0, c1 = max(0, int((min(ox, ex) - reach) / l)), min(w - 1, int((max(ox, ex) + reach) / l))
        r0, r1 = max(0, int(h - 1 - (max(oy, ey) + reach) / l)), min(h - 1, int(h - 1 - (min(oy, ey) - reach) / l) + 1)
        for r in range(r0, r1 + 1):
            for c in range(c0, c1 + 1):
                # distance from the sweep segment to the cell square, by sampling the segment
                x0, x1, y0, y1 = c * l, (c + 1) * l, (h - 1 - r) * l, (h - r) * l
                best = math.inf
                for t in (0.0, 0.25, 0.5, 0.75, 1.0):
                    px, py = ox + t * (ex - ox), oy + t * (ey - oy)
                    dx, dy = max(x0 - px, 0.0, px - x1), max(y0 - py, 0.0, py - y1)
                    best = min(best, math.hypot(dx, dy))
                if best <= rad + inflate:
                    marked[r, c] = True
    return marked


def window_path(grid: GridMap, here: Cell, path: list[Cell], index: int, marked: np.ndarray, size: int, planner: str,
                options: dict, seed: int) -> list[Cell] | None:
    """The joined path from ``here`` (window plan, then the global path beyond it), or None when nothing blocks it."""
    h, w = grid.shape
    half = size // 2
    r0, r1 = max(0, here[0] - half), min(h, here[0] + half + 1)
    c0, c1 = max(0, here[1] - half), min(w, here[1] + half + 1)

    def inside(c: Cell) -> bool:
        return r0 <= c[0] < r1 and c0 <= c[1] < c1

    index = min(max(0, index), len(path) - 1)
    j = index
    while j + 1 < len(path) and inside(path[j + 1]):
        j += 1
    ahead = path[index:j + 1]
    if not any(marked[c] for c in ahead if c != here):
        return None
    while j > index and marked[path[j]]:
        j -= 1
    exit_cell = path[j]
    if exit_cell == here or marked[exit_cell]:
        return None
    occ = grid.occupancy[r0:r1, c0:c1] | marked[r0:r1, c0:c1]
    occ = occ.copy()
    occ[here[0] - r0, here[1] - c0] = False
    sub = GridMap(occ, grid.cell_size)
    res = plan(sub, (here[0] - r0, here[1] - c0), (exit_cell[0] - r0, exit_cell[1] - c0), planner=planner, seed=seed,
               **options)
    if not res.success:
        return None
    local = [(r + r0, c + c0) for r, c in res.path]
    return local + list(path[j + 1:])


def global_replan(grid: GridMap, here: Cell, goal: Cell, marked: np.ndarray, planner: str, options: dict,
                  seed: int) -> list[Cell] | None:
    """A new global path from ``here`` to ``goal`` around the marked cells, or None when there is none."""
    occ = grid.occupancy | marked
    occ = occ.copy()
    occ[here] = False
    occ[goal] = grid.occupancy[goal]
    res = plan(GridMap(occ, grid.cell_size), here, goal, planner=planner, seed=seed, **options)
    return list(res.path) if res.success else None
