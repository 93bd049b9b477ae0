"""A* (octile heuristic) and Dijkstra over the move matrix D: the optimum under the same rules.

Both run one numba kernel with an array-backed binary heap and lazy deletion. The octile
distance is admissible and consistent for 8-connected moves with or without corner cutting, so
A* returns an optimal path under any rule set expressed as a move matrix.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np

from agv_aco.core.grid import DIRECTION_COLS as _DC
from agv_aco.core.grid import DIRECTION_ROWS as _DR
from agv_aco.core.grid import SQRT2, Cell, GridMap
from agv_aco.core.moves import DEAD_CORNER_MODES, move_matrix
from agv_aco.planners.result import PlanResult, make_result
from agv_aco.validate import Bool, Choice, check_fields, option


@dataclass(frozen=True)
class SearchConfig:
    """The options of A* and Dijkstra: the move rules they search under."""

    corner_cutting: bool = option(False, Bool(), "allow diagonal steps past an obstacle corner (the unsafe rule)")
    dead_corners: str = option("none", Choice(*DEAD_CORNER_MODES), "dead-corner pruning: none, single, fixpoint")

    def __post_init__(self) -> None:
        check_fields(self)


@numba.njit(cache=True, inline="always")
def _before(f1, g1, f2, g2):
    """Heap order: smaller f first; on equal f the larger g (deeper node) first."""
    return f1 < f2 or (f1 == f2 and g1 > g2)


@numba.njit(cache=True, inline="always")
def _heap_push(keys, vals, size, f, g, val):
    """Sift (f, g, val) up into the heap of ``size`` entries; capacity is the caller's job."""
    i = size
    while i > 0:
        p = (i - 1) >> 1
        if not _before(f, g, keys[p, 0], keys[p, 1]):
            break
        keys[i, 0] = keys[p, 0]
        keys[i, 1] = keys[p, 1]
        vals[i] = vals[p]
        i = p
    keys[i, 0] = f
    keys[i, 1] = g
    vals[i] = val
    return size + 1


@numba.njit(cache=True, inline="always")
def _heap_pop(keys, vals, size):
    """Remove the top entry; returns (its value, the new size)."""
    top_v = vals[0]
    size -= 1
    f, g, val = keys[size, 0], keys[size, 1], vals[size]
    i = 0
    while True:
        c = 2 * i + 1
        if c >= size:
            break
        if c + 1 < size and _before(keys[c + 1, 0], keys[c + 1, 1], keys[c, 0], keys[c, 1]):
            c += 1
        if not _before(keys[c, 0], keys[c, 1], f, g):
            break
        keys[i, 0] = keys[c, 0]
        keys[i, 1] = keys[c, 1]
        vals[i] = vals[c]
        i = c
    if size > 0:
        keys[i, 0] = f
        keys[i, 1] = g
        vals[i] = val
    return top_v, size


@numba.njit(cache=True)
def _search(mask, steps, width, start, goal, weight, cell_size):
    """Best-first search; weight 1 gives A*, weight 0 Dijkstra. Returns (path, length, expanded).

    ``mask[u]`` has bit k set when the move in direction k is allowed; ``steps[k]`` is its length.
    A byte per cell instead of D's 64 keeps the search in cache on 512x512 maps.
    """
    n = mask.shape[0]
    offsets = _DR * width + _DC
    g = np.full(n, np.inf)
    parent = np.full(n, -1, dtype=np.int64)
    closed = np.zeros(n, dtype=np.bool_)
    keys = np.empty((1024, 2))
    vals = np.empty(1024, dtype=np.int64)
    gr, gc = goal // width, goal % width
    g[start] = 0.0
    size = _heap_push(keys, vals, 0, 0.0, 0.0, start)
    expanded = 0
    while size > 0:
        u, size = _heap_pop(keys, vals, size)
        if closed[u]:
            continue
        closed[u] = True
        expanded += 1
        if u == goal:
            break
        gu = g[u]
        ur, uc = u // width, u % width
        mu = mask[u]
        for k in range(8):
            if not (mu >> k) & 1:
                continue
            step = steps[k]
            v = u + offsets[k]
            if closed[v]:
                continue
            nd = gu + step
            if nd < g[v]:
                g[v] = nd
                parent[v] = u
                h = 0.0
                if weight > 0.0:
                    dr = abs(ur + _DR[k] - gr)
                    dc = abs(uc + _DC[k] - gc)
                    h = (max(dr, dc) + (SQRT2 - 1.0) * min(dr, dc)) * cell_size * weight
                if size == keys.shape[0]:
                    grown_k = np.empty((2 * size, 2))
                    grown_v = np.empty(2 * size, dtype=np.int64)
                    grown_k[:size] = keys
                    grown_v[:size] = vals
                    keys, vals = grown_k, grown_v
                size = _heap_push(keys, vals, size, nd + h, nd, v)
    if not closed[goal]:
        return np.empty(0, dtype=np.int64), np.inf, expanded
    count = 1
    v = goal
    while v != start:
        v = parent[v]
        count += 1
    path = np.empty(count, dtype=np.int64)
    v = goal
    for i in range(count - 1, -1, -1):
        path[i] = v
        v = parent[v]
    return path, g[goal], expanded


def _move_mask(grid: GridMap, d: np.ndarray, key: tuple) -> tuple[np.ndarray, np.ndarray]:
    """The allowed moves of D as one bit per direction, and the length of a step in each direction."""

    def make() -> tuple[np.ndarray, np.ndarray]:
        bits = (np.isfinite(d).astype(np.uint8) << np.arange(8, dtype=np.uint8)).sum(axis=1).astype(np.uint8)
        steps = np.where(np.arange(8) % 2 == 0, SQRT2, 1.0) * grid.cell_size
        return bits, steps

    return grid.cached(("astar-mask", *key), make)


def _run(grid: GridMap, start: Cell, goal: Cell, weight: float, config: SearchConfig) -> PlanResult:
    corner_cutting, dead_corners = config.corner_cutting, config.dead_corners
    t0 = time.perf_counter()
    s, e = grid.index(start), grid.index(goal)
    d = move_matrix(grid, bool(corner_cutting), dead_corners, e)
    t1 = time.perf_counter()
    mask, steps = _move_mask(grid, d, (bool(corner_cutting), dead_corners, e if dead_corners != "none" else -1))
    idx, length, expanded = _search(mask, steps, grid.width, s, e, weight, grid.cell_size)
    t2 = time.perf_counter()
    path = [grid.cell(i) for i in idx]
    stats = {"time_s": t2 - t0, "search_time_s": t2 - t1, "setup_time_s": t1 - t0, "expanded": int(expanded)}
    name = "astar" if weight > 0 else "dijkstra"
    if len(path) == 0:
        return make_result(grid, name, [], stats, reason=f"goal {tuple(goal)} is unreachable from start {tuple(start)}")
    res = make_result(grid, name, path, stats)
    res.length = float(length)
    return res


def astar(grid: GridMap, start: Cell, goal: Cell, config: SearchConfig = SearchConfig(), seed: Any = None) -> PlanResult:
    """Optimal path by A* with the octile heuristic under the config's move rules (``seed`` is unused)."""
    return _run(grid, start, goal, 1.0, config)


def dijkstra(grid: GridMap, start: Cell, goal: Cell, config: SearchConfig = SearchConfig(), seed: Any = None) -> PlanResult:
    """Optimal path by Dijkstra (A* with a zero heuristic); a cross-check of A* (``seed`` is unused)."""
    return _run(grid, start, goal, 0.0, config)
