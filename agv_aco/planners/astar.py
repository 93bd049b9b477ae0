"""A* (octile heuristic) and Dijkstra over the move matrix D: the optimum under the same rules.

Both run one numba kernel with an array-backed binary heap (:mod:`agv_aco.planners.heap`) and lazy
deletion. The octile distance is admissible and consistent for 8-connected moves with or without corner
cutting, so A* returns an optimal path under any rule set expressed as a move matrix. With a
``footprint`` (the option group of :mod:`agv_aco.core.footprint_options`) they search (cell, heading)
states instead (:func:`agv_aco.planners.states.search_states`). :func:`check_search_limits` refuses a
search whose estimated memory is above ``max_memory_mb`` before anything is allocated.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np

from agv_aco.core.footprint_options import FOOTPRINT_DOC as FOOTPRINT_DOC
from agv_aco.core.footprint_options import FOOTPRINT_RULE as FOOTPRINT_RULE
from agv_aco.core.footprint_options import MARGIN_DOC as MARGIN_DOC
from agv_aco.core.footprint_options import TURN_COST_DOC as TURN_COST_DOC
from agv_aco.core.footprint_options import footprint_of, footprint_options
from agv_aco.core.grid import DIRECTION_COLS as _DC
from agv_aco.core.grid import DIRECTION_ROWS as _DR
from agv_aco.core.grid import Cell, GridMap
from agv_aco.core.moves import DEAD_CORNER_MODES, move_matrix
from agv_aco.planners.heap import heap_pop, heap_push, octile, push_growing
from agv_aco.planners.result import PlanResult, make_result
from agv_aco.planners.states import footprint_failure, footprint_moves, search_states, state_slots, states_to_plan, step_lengths
from agv_aco.validate import Bool, Choice, Real, check_fields, option

#: peak bytes per cell of a point-robot search (the move matrix D, its bit mask, g, parent, closed, the heap):
#: measured 82 by the peak RSS of one corner-to-corner search on open and shelved 1200x1200 maps
SEARCH_BYTES_PER_CELL = 100
#: peak bytes per cell of the (cell, heading) search, as if every cell had 9 states (g, parent, closed: 17 bytes
#: each) on top of the point search's tables and the footprint tables: measured 106 with free turns on an open
#: map (one state per turn cell) and 251 with a turn cost on a shelved one (9 everywhere)
STATE_BYTES_PER_CELL = SEARCH_BYTES_PER_CELL + 9 * 18
#: the default limit: admits a point search on about 10.7 million cells (3,270 x 3,270), refuses a 4001 x 4002
#: warehouse (about 1,530 MB)
DEFAULT_SEARCH_MEMORY_MB = 1024.0


@dataclass(frozen=True)
@footprint_options
class SearchConfig:
    """The options of A* and Dijkstra: the move rules they search under, their memory limit and the footprint group."""

    corner_cutting: bool = option(False, Bool(), "allow diagonal steps past an obstacle corner (the unsafe rule)")
    dead_corners: str = option("none", Choice(*DEAD_CORNER_MODES), "dead-corner pruning: none, single, fixpoint")
    max_memory_mb: float = option(DEFAULT_SEARCH_MEMORY_MB, Real(1.0),
                                  "refuse a search whose estimated memory is above this (MB)")

    def __post_init__(self) -> None:
        check_fields(self)


def _bytes_per_cell(config: SearchConfig) -> int:
    return SEARCH_BYTES_PER_CELL if config.footprint is None else STATE_BYTES_PER_CELL


def estimate_search_memory(config: SearchConfig, n_cells: int) -> float:
    """Estimated peak memory (MB) of one A* or Dijkstra search on ``n_cells`` cells (the heading search: 9 states each)."""
    return n_cells * _bytes_per_cell(config) / 2**20


def check_search_limits(config: SearchConfig, grid: GridMap) -> None:
    """Refuse a search whose estimated memory is above ``max_memory_mb``, before anything is allocated."""
    n = grid.n_cells
    memory = estimate_search_memory(config, n)
    if memory > config.max_memory_mb:
        what = "the (cell, heading) search" if config.footprint is not None else "the search"
        fit = int(config.max_memory_mb * 2**20 // _bytes_per_cell(config))
        raise ValueError(f"{what} on a {grid.height}x{grid.width} map ({n:,} cells) needs about {memory:,.0f} MB, above "
                         f"the limit option max_memory_mb={config.max_memory_mb:g}; at most {fit:,} cells fit "
                         "(or raise max_memory_mb)")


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
    size = heap_push(keys, vals, 0, 0.0, 0.0, start)
    expanded = 0
    while size > 0:
        u, size = heap_pop(keys, vals, size)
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
                h = octile(ur + _DR[k] - gr, uc + _DC[k] - gc, cell_size, weight)
                keys, vals, size = push_growing(keys, vals, size, nd + h, nd, v)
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


def _run_footprint(grid: GridMap, start: Cell, goal: Cell, weight: float, config: SearchConfig) -> PlanResult:
    """A* (weight 1) or Dijkstra (0) on (cell, heading) states (:func:`agv_aco.planners.states.search_states`)."""
    t0 = time.perf_counter()
    fp = footprint_of(config)
    s, e = grid.index(start), grid.index(goal)
    d = move_matrix(grid, bool(config.corner_cutting), config.dead_corners, e)
    bits, turn_ok, t_pre = footprint_moves(grid, fp, d, (bool(config.corner_cutting), config.dead_corners,
                                                        e if config.dead_corners != "none" else -1))
    t1 = time.perf_counter()
    steps = step_lengths(grid)
    tc = float(config.turn_cost)
    base = state_slots(grid, turn_ok, tc == 0.0, (fp.length, fp.width, fp.margin))
    idx, cost, expanded = search_states(bits, turn_ok, steps, grid.width, s, e, weight, grid.cell_size, tc, base)
    t2 = time.perf_counter()
    name = "astar" if weight > 0 else "dijkstra"
    stats = {"time_s": t2 - t0, "search_time_s": t2 - t1, "setup_time_s": t1 - t0, "expanded": int(expanded),
             "footprint": (fp.length, fp.width), "margin": fp.margin, "turn_cost": float(config.turn_cost),
             "footprint_precompute_s": t_pre}
    if len(idx) == 0:
        return make_result(grid, name, [], stats, reason=footprint_failure(grid, fp, bits, turn_ok, start, goal))
    cells, headings, turn_points, units = states_to_plan(grid, idx)
    res = make_result(grid, name, cells, stats)
    res.headings, res.turn_points = headings, turn_points
    res.length = float(cost) - float(config.turn_cost) * units
    stats.update(cost=float(cost), turn_units=units)
    return res


def _move_mask(grid: GridMap, d: np.ndarray, key: tuple) -> tuple[np.ndarray, np.ndarray]:
    """The allowed moves of D as one bit per direction, and the length of a step in each direction."""

    def make() -> tuple[np.ndarray, np.ndarray]:
        bits = (np.isfinite(d).astype(np.uint8) << np.arange(8, dtype=np.uint8)).sum(axis=1).astype(np.uint8)
        return bits, step_lengths(grid)

    return grid.cached(("astar-mask", *key), make)


def _run(grid: GridMap, start: Cell, goal: Cell, weight: float, config: SearchConfig) -> PlanResult:
    check_search_limits(config, grid)
    if config.footprint is not None:
        return _run_footprint(grid, start, goal, weight, config)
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
