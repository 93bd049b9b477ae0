"""A* (octile heuristic) and Dijkstra over the move matrix D: the optimum under the same rules.

Both run one numba kernel with an array-backed binary heap and lazy deletion. The octile
distance is admissible and consistent for 8-connected moves with or without corner cutting, so
A* returns an optimal path under any rule set expressed as a move matrix.
"""

from __future__ import annotations

import time

import numba
import numpy as np

from agv_aco.grid import DIRECTION_OFFSETS, SQRT2, GridMap
from agv_aco.moves import DEAD_CORNER_MODES, move_matrix, neighbour_table


@numba.njit(cache=True, inline="always")
def _before(f1, g1, f2, g2):
    """Heap order: smaller f first; on equal f the larger g (deeper node) first."""
    return f1 < f2 or (f1 == f2 and g1 > g2)


@numba.njit(cache=True)
def _heap_push(keys, vals, size, f, g, val):
    if size >= keys.shape[0]:
        nk = np.empty((keys.shape[0] * 2, 2))
        nv = np.empty(keys.shape[0] * 2, dtype=np.int64)
        nk[:size] = keys[:size]
        nv[:size] = vals[:size]
        keys, vals = nk, nv
    i = size
    while i > 0:
        p = (i - 1) >> 1
        if not _before(f, g, keys[p, 0], keys[p, 1]):
            break
        keys[i] = keys[p]
        vals[i] = vals[p]
        i = p
    keys[i, 0] = f
    keys[i, 1] = g
    vals[i] = val
    return keys, vals, size + 1


@numba.njit(cache=True)
def _heap_pop(keys, vals, size):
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
        keys[i] = keys[c]
        vals[i] = vals[c]
        i = c
    if size > 0:
        keys[i, 0] = f
        keys[i, 1] = g
        vals[i] = val
    return top_v, size


@numba.njit(cache=True)
def _search(d, nb, width, start, goal, weight, cell_size):
    """Best-first search; weight 1 gives A*, weight 0 Dijkstra. Returns (path, length, expanded)."""
    n = d.shape[0]
    g = np.full(n, np.inf)
    parent = np.full(n, -1, dtype=np.int64)
    closed = np.zeros(n, dtype=np.bool_)
    keys = np.empty((1024, 2))
    vals = np.empty(1024, dtype=np.int64)
    gr, gc = goal // width, goal % width
    g[start] = 0.0
    keys, vals, size = _heap_push(keys, vals, 0, 0.0, 0.0, start)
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
        for k in range(8):
            step = d[u, k]
            if step == np.inf:
                continue
            v = nb[u, k]
            if closed[v]:
                continue
            nd = gu + step
            if nd < g[v]:
                g[v] = nd
                parent[v] = u
                h = 0.0
                if weight > 0.0:
                    dr = abs(v // width - gr)
                    dc = abs(v % width - gc)
                    h = (max(dr, dc) + (SQRT2 - 1.0) * min(dr, dc)) * cell_size * weight
                keys, vals, size = _heap_push(keys, vals, size, nd + h, nd, v)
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


def _run(grid: GridMap, start: tuple[int, int], goal: tuple[int, int], weight: float,
         corner_cutting: bool, dead_corners: str):
    from agv_aco.planners.base import make_result  # local: base imports the planners

    if dead_corners not in DEAD_CORNER_MODES:
        raise ValueError(f"dead_corners must be one of {DEAD_CORNER_MODES}, got {dead_corners!r}")
    t0 = time.perf_counter()
    s, e = grid.index(start), grid.index(goal)
    d = move_matrix(grid, bool(corner_cutting), dead_corners, e)
    t1 = time.perf_counter()
    idx, length, expanded = _search(d, neighbour_table(grid), grid.width, s, e, weight, grid.cell_size)
    t2 = time.perf_counter()
    path = [grid.cell(i) for i in idx]
    stats = {"time_s": t2 - t0, "search_time_s": t2 - t1, "setup_time_s": t1 - t0, "expanded": int(expanded)}
    name = "astar" if weight > 0 else "dijkstra"
    if len(path) == 0:
        return make_result(grid, name, [], stats, reason=f"goal {tuple(goal)} is unreachable from start {tuple(start)}")
    res = make_result(grid, name, path, stats)
    res.length = float(length)
    return res


def astar(grid: GridMap, start, goal, *, corner_cutting: bool = False, dead_corners: str = "none"):
    """Optimal path by A* with the octile heuristic under the given move rules."""
    return _run(grid, start, goal, 1.0, corner_cutting, dead_corners)


def dijkstra(grid: GridMap, start, goal, *, corner_cutting: bool = False, dead_corners: str = "none"):
    """Optimal path by Dijkstra (A* with a zero heuristic); a cross-check of A*."""
    return _run(grid, start, goal, 0.0, corner_cutting, dead_corners)


__all__ = ["astar", "dijkstra", "DIRECTION_OFFSETS"]
