"""The search over (cell, heading) states of an AGV with a footprint: the move graph A* and the ACO lattice share.

:func:`footprint_moves` turns the footprint tables of :mod:`agv_aco.core.footprint` and a move matrix into
one bit per allowed, footprint-clear move; :func:`search_states` is the best-first search on those moves
with in-place turns where the turn disc is clear (weight 1: A*, 0: Dijkstra); :func:`state_slots` sizes
its tables, :func:`states_to_plan` turns its cells into headings and turn points and
:func:`footprint_failure` says which constraint blocks a task no safe path solves. A* and Dijkstra
(:mod:`agv_aco.planners.astar`) and the footprint colony (:mod:`agv_aco.planners.aco.lattice`) use them.
"""

from __future__ import annotations

import numba
import numpy as np

from agv_aco.core.footprint import Footprint, footprint_tables, heading_units
from agv_aco.core.grid import DIRECTION_COLS as _DC
from agv_aco.core.grid import DIRECTION_ROWS as _DR
from agv_aco.core.grid import SQRT2, Cell, GridMap, direction_label
from agv_aco.planners.heap import heap_pop, heap_push, octile, push_growing


@numba.njit(cache=True)
def search_states(mask, turn_ok, steps, width, start, goal, weight, cell_size, turn_cost, base):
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
    size = heap_push(keys, vals, 0, 0.0, 0.0, start * 9 + 8)
    expanded = 0
    found = -1
    found_i = -1
    while size > 0:
        s, size = heap_pop(keys, vals, size)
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
            h = octile(ur + _DR[k] - gr, uc + _DC[k] - gc, cell_size, weight)
            keys, vals, size = push_growing(keys, vals, size, nd + h, nd, v)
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
    """``base`` of :func:`search_states`: cumulative slots per cell (1 for a turn cell when turns are free, else 9)."""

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
    steps = step_lengths(grid)
    every = np.ones_like(turn_ok)
    idx, _, _ = search_states(bits, every, steps, grid.width, s, e, 0.0, grid.cell_size, 0.0,
                               state_slots(grid, every, True))
    if len(idx) > 0:
        start_note = "; the start cannot turn" if not turn_ok[s] else ""
        return (f"no safe path for this footprint: the moves connect start and goal but the {what} would have to "
                f"turn in place where the disc of its half diagonal ({r_turn:.3g} m with the margin) is not "
                f"clear{start_note}")
    return (f"no safe path for this footprint: the corridors between start {tuple(start)} and goal {tuple(goal)} are "
            f"too narrow for the {what} (no chain of footprint-clear moves links them, even with turns anywhere)")



def step_lengths(grid: GridMap) -> np.ndarray:
    """The length (m) of a step in each of the 8 directions (diagonals first, as the direction order has them)."""
    return np.where(np.arange(8) % 2 == 0, SQRT2, 1.0) * grid.cell_size
