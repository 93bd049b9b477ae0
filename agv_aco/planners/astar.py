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

from agv_aco.core.footprint import Footprint, footprint_tables, heading_units
from agv_aco.core.grid import DIRECTION_COLS as _DC
from agv_aco.core.grid import DIRECTION_ROWS as _DR
from agv_aco.core.grid import SQRT2, Cell, GridMap, direction_label
from agv_aco.core.moves import DEAD_CORNER_MODES, move_matrix
from agv_aco.planners.result import PlanResult, make_result
from agv_aco.validate import Bool, Choice, Optional, Pair, Real, check_fields, option

#: the footprint options every planner takes (SearchConfig and AcoConfig declare the same three)
FOOTPRINT_RULE = Optional(Pair(Real(0.01, 100.0), "a (length, width) pair"))
FOOTPRINT_DOC = "AGV (length, width) in m: plan on (cell, heading) states with footprint-safe moves (None: point robot)"
MARGIN_DOC = "m the footprint keeps from obstacles and the map edge (with footprint)"
TURN_COST_DOC = "cost (m) per 45-degree in-place turn (with footprint)"


@dataclass(frozen=True)
class SearchConfig:
    """The options of A* and Dijkstra: the move rules they search under."""

    corner_cutting: bool = option(False, Bool(), "allow diagonal steps past an obstacle corner (the unsafe rule)")
    dead_corners: str = option("none", Choice(*DEAD_CORNER_MODES), "dead-corner pruning: none, single, fixpoint")
    footprint: tuple[float, float] | None = option(None, FOOTPRINT_RULE, FOOTPRINT_DOC)
    margin: float = option(0.05, Real(0.0, 10.0), MARGIN_DOC)
    turn_cost: float = option(0.0, Real(0.0, 1e6), TURN_COST_DOC)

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
def _push_growing(keys, vals, size, f, g, val):
    """:func:`_heap_push`, doubling the heap's arrays first when they are full; returns (keys, vals, size)."""
    if size == keys.shape[0]:
        grown_k = np.empty((2 * size, 2))
        grown_v = np.empty(2 * size, dtype=np.int64)
        grown_k[:size] = keys
        grown_v[:size] = vals
        keys, vals = grown_k, grown_v
    return keys, vals, _heap_push(keys, vals, size, f, g, val)


@numba.njit(cache=True, inline="always")
def _octile(dr, dc, cell_size, weight):
    """The octile distance of a (rows, cols) offset in metres, times ``weight`` (0 when the weight is 0: Dijkstra)."""
    if weight <= 0.0:
        return 0.0
    dr, dc = abs(dr), abs(dc)
    return (max(dr, dc) + (SQRT2 - 1.0) * min(dr, dc)) * cell_size * weight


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
                h = _octile(ur + _DR[k] - gr, uc + _DC[k] - gc, cell_size, weight)
                keys, vals, size = _push_growing(keys, vals, size, nd + h, nd, v)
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


@numba.njit(cache=True)
def _search_states(mask, turn_ok, steps, width, start, goal, weight, cell_size, turn_cost, base):
    """Best-first search over states ``u * 9 + h``: the cell and the heading the AGV arrived with.

    From a state the AGV drives on along ``h`` (``mask`` bits are the footprint-clear moves), or, where
    ``turn_ok[u]`` (the turn disc is clear), turns in place and takes any allowed move, paying ``turn_cost``
    per 45 degrees of the shorter turn: the same costs as separate 45-degree turn steps, in one edge.
    ``h = 8`` is "any heading": the start (the AGV is placed facing its first move) and, when turns are
    free, every turn cell (its arrival heading does not matter), which keeps the search near the point
    robot's size where the AGV can turn everywhere. Any state at the goal cell ends the search.
    The tables hold ``base[u + 1] - base[u]`` slots per cell (:func:`state_slots`: 1 where only h = 8
    occurs, else 9), so memory stays near the point robot's where the AGV can turn everywhere.
    Returns (cells of the path, its cost, expanded); the headings are the directions of the moves.
    """
    n = mask.shape[0]
    ns = base[n]
    offsets = _DR * width + _DC
    g = np.full(ns, np.inf)
    parent = np.full(ns, -1, dtype=np.int64)
    closed = np.zeros(ns, dtype=np.bool_)
    keys = np.empty((1024, 2))
    vals = np.empty(1024, dtype=np.int64)
    gr, gc = goal // width, goal % width
    free_turns = turn_cost == 0.0
    i0 = base[start] + (8 if base[start + 1] - base[start] == 9 else 0)
    g[i0] = 0.0
    size = _heap_push(keys, vals, 0, 0.0, 0.0, start * 9 + 8)
    expanded = 0
    found = -1
    found_i = -1
    while size > 0:
        s, size = _heap_pop(keys, vals, size)
        u = s // 9
        hd = s % 9
        si = base[u] + (hd if base[u + 1] - base[u] == 9 else 0)
        if closed[si]:
            continue
        closed[si] = True
        expanded += 1
        if u == goal:
            found = s
            found_i = si
            break
        gs = g[si]
        ur, uc = u // width, u % width
        mu = mask[u]
        can_turn = hd == 8 or turn_ok[u]
        for k in range(8):
            if not (mu >> k) & 1:
                continue
            if k != hd and not can_turn:
                continue
            nd = gs + steps[k]
            if hd != 8 and k != hd:
                dd = abs(hd - k)
                nd += turn_cost * min(dd, 8 - dd)
            vc = u + offsets[k]
            v = vc * 9 + (8 if free_turns and turn_ok[vc] else k)
            vi = base[vc] + (v % 9 if base[vc + 1] - base[vc] == 9 else 0)
            if closed[vi] or nd >= g[vi]:
                continue
            g[vi] = nd
            parent[vi] = s
            h = _octile(ur + _DR[k] - gr, uc + _DC[k] - gc, cell_size, weight)
            keys, vals, size = _push_growing(keys, vals, size, nd + h, nd, v)
    if found < 0:
        return np.empty(0, dtype=np.int64), np.inf, expanded
    count = 1
    v = found
    while True:
        u = v // 9
        vi = base[u] + (v % 9 if base[u + 1] - base[u] == 9 else 0)
        if parent[vi] < 0:
            break
        v = parent[vi]
        count += 1
    out = np.empty(count, dtype=np.int64)
    v = found
    for i in range(count - 1, -1, -1):
        u = v // 9
        out[i] = u
        vi = base[u] + (v % 9 if base[u + 1] - base[u] == 9 else 0)
        v = parent[vi]
    return out, g[found_i], expanded


def state_slots(grid: GridMap, turn_ok: np.ndarray, free_turns: bool, key: tuple | None = None) -> np.ndarray:
    """``base`` of :func:`_search_states`: cumulative slots per cell (1 for a turn cell when turns are free, else 9)."""

    def make() -> np.ndarray:
        slots = np.where(turn_ok, 1, 9) if free_turns else np.full(turn_ok.shape[0], 9)
        return np.concatenate(([0], np.cumsum(slots))).astype(np.int64)

    return make() if key is None else grid.cached(("footprint-slots", bool(free_turns), *key), make)


def footprint_moves(grid: GridMap, fp: Footprint, d: np.ndarray, key: tuple | None = None
                    ) -> tuple[np.ndarray, np.ndarray, float]:
    """(move bits per cell: footprint-clear and allowed by the move matrix ``d``, turn_ok, precompute seconds).

    ``key`` names the rules ``d`` was made under; with it the bits are cached on the map too.
    """
    move_ok, turn_ok, t_pre = footprint_tables(grid, fp)

    def make() -> np.ndarray:
        allowed = move_ok & np.isfinite(d)
        return (allowed.astype(np.uint8) << np.arange(8, dtype=np.uint8)).sum(axis=1).astype(np.uint8)

    bits = make() if key is None else grid.cached(("footprint-bits", fp.length, fp.width, fp.margin, *key), make)
    return bits, turn_ok, t_pre


def states_to_plan(grid: GridMap, cells_idx: np.ndarray) -> tuple[list[Cell], list[int], list[int], int]:
    """Path cells -> (cells, heading leaving each cell (the last: arriving), turn-point indices, 45-degree units)."""
    cells = [grid.cell(int(u)) for u in cells_idx]
    headings = [direction_label(b[0] - a[0], b[1] - a[1]) - 1 for a, b in zip(cells[:-1], cells[1:], strict=True)]
    headings.append(headings[-1] if headings else 0)
    turn_points = [i for i in range(1, len(cells) - 1) if headings[i] != headings[i - 1]]
    units = sum(heading_units(headings[i - 1], headings[i]) for i in turn_points)
    return cells, headings, turn_points, units


def footprint_failure(grid: GridMap, fp: Footprint, bits: np.ndarray, turn_ok: np.ndarray, start: Cell,
                      goal: Cell) -> str:
    """Which constraint blocks every safe path (the reason of a failed footprint-aware plan)."""
    s, e = grid.index(start), grid.index(goal)
    what = fp.describe()
    r_turn = fp.half_diagonal + fp.margin
    if bits[s] == 0:
        return (f"no safe path for this footprint: the {what} cannot leave start {tuple(start)} in any heading "
                "(every move out of it is too narrow)")
    incoming = any((bits[grid.index((goal[0] - dr, goal[1] - dc))] >> k) & 1
                   for k, (dr, dc) in enumerate(zip(_DR, _DC, strict=True))
                   if grid.in_bounds((goal[0] - int(dr), goal[1] - int(dc))))
    if not incoming:
        return f"no safe path for this footprint: no move into goal {tuple(goal)} is wide enough for the {what}"
    steps = np.where(np.arange(8) % 2 == 0, SQRT2, 1.0) * grid.cell_size
    every = np.ones_like(turn_ok)
    idx, _, _ = _search_states(bits, every, steps, grid.width, s, e, 0.0, grid.cell_size, 0.0,
                               state_slots(grid, every, True))
    if len(idx) > 0:
        start_note = "; the start cannot turn" if not turn_ok[s] else ""
        return (f"no safe path for this footprint: the moves connect start and goal but the {what} would have to "
                f"turn in place where the disc of its half diagonal ({r_turn:.3g} m with the margin) is not "
                f"clear{start_note}")
    return (f"no safe path for this footprint: the corridors between start {tuple(start)} and goal {tuple(goal)} are "
            f"too narrow for the {what} (no chain of footprint-clear moves links them, even with turns anywhere)")


def _run_footprint(grid: GridMap, start: Cell, goal: Cell, weight: float, config: SearchConfig) -> PlanResult:
    t0 = time.perf_counter()
    fp = Footprint(float(config.footprint[0]), float(config.footprint[1]), float(config.margin))
    s, e = grid.index(start), grid.index(goal)
    d = move_matrix(grid, bool(config.corner_cutting), config.dead_corners, e)
    bits, turn_ok, t_pre = footprint_moves(grid, fp, d, (bool(config.corner_cutting), config.dead_corners,
                                                        e if config.dead_corners != "none" else -1))
    t1 = time.perf_counter()
    steps = np.where(np.arange(8) % 2 == 0, SQRT2, 1.0) * grid.cell_size
    tc = float(config.turn_cost)
    base = state_slots(grid, turn_ok, tc == 0.0, (fp.length, fp.width, fp.margin))
    idx, cost, expanded = _search_states(bits, turn_ok, steps, grid.width, s, e, weight, grid.cell_size, tc, base)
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
        steps = np.where(np.arange(8) % 2 == 0, SQRT2, 1.0) * grid.cell_size
        return bits, steps

    return grid.cached(("astar-mask", *key), make)


def _run(grid: GridMap, start: Cell, goal: Cell, weight: float, config: SearchConfig) -> PlanResult:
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
