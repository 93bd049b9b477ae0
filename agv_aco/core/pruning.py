"""Simplicial-cell pruning: remove the cells no shortest path can use, before a search walks the map.

A cell ``v`` (not the start or the goal) is *simplicial* when every cell that may step into it may
also step directly to every cell it may step to: for any ``a -> v -> b`` the move ``a -> b`` exists.
Two steps are at least 2 cell lengths and one step at most sqrt(2), so the direct move is strictly
shorter and no shortest path visits ``v``. Removing ``v`` keeps this true for the rest, so cells are
removed one by one (a FIFO worklist, deterministic) until none is simplicial. What goes: dead-end
corridors of width 1 and 2 (a width-2 corridor peels from its end, two cells per row), pockets,
isolated cells and room corners. The optimum is kept exactly and every path in the pruned graph is a
path of the original one. This is the simplest case of the "swamps" of Pochter et al. (AAAI 2010),
areas a search may skip without losing optimality.
"""

from __future__ import annotations

import numba
import numpy as np

from agv_aco.core.grid import DIRECTION_COLS, DIRECTION_ROWS


def _offset_table() -> np.ndarray:
    """Direction index of each (d_row, d_col) in {-1, 0, 1}^2 at ``(d_row + 1) * 3 + d_col + 1`` (-1: none)."""
    t = np.full(9, -1, dtype=np.int64)
    for k in range(8):
        t[(DIRECTION_ROWS[k] + 1) * 3 + DIRECTION_COLS[k] + 1] = k
    return t


_OFFSET = _offset_table()
_OPPOSITE = np.array([_OFFSET[(1 - DIRECTION_ROWS[k]) * 3 + 1 - DIRECTION_COLS[k]] for k in range(8)], dtype=np.int64)


@numba.njit(cache=True)
def _simplicial(v, d, nb, removed, dr, dc, offset, opposite):
    for ka in range(8):  # a -> v
        a = nb[v, ka]
        if a < 0 or removed[a] or d[a, opposite[ka]] == np.inf:
            continue
        for kb in range(8):  # v -> b
            if kb == ka or d[v, kb] == np.inf:
                continue
            b = nb[v, kb]
            if removed[b]:
                continue
            rr = dr[kb] - dr[ka]
            cc = dc[kb] - dc[ka]
            if rr < -1 or rr > 1 or cc < -1 or cc > 1:
                return False
            if d[a, offset[(rr + 1) * 3 + cc + 1]] == np.inf:
                return False
    return True


@numba.njit(cache=True)
def _prune(d, nb, keep_a, keep_b, dr, dc, offset, opposite):
    n = d.shape[0]
    removed = np.zeros(n, dtype=np.bool_)
    queued = np.zeros(n, dtype=np.bool_)
    free = np.zeros(n, dtype=np.bool_)  # a cell with a move out or in (obstacles have neither)
    for v in range(n):
        for k in range(8):
            if d[v, k] != np.inf:
                free[v] = True
                free[nb[v, k]] = True
    ring = np.empty(n, dtype=np.int64)
    head = 0
    size = 0
    for v in range(n):
        if free[v] and v != keep_a and v != keep_b:
            ring[size] = v
            queued[v] = True
            size += 1
    while size > 0:
        v = ring[head]
        head = (head + 1) % n
        size -= 1
        queued[v] = False
        if removed[v] or not _simplicial(v, d, nb, removed, dr, dc, offset, opposite):
            continue
        removed[v] = True
        for k in range(8):
            u = nb[v, k]
            if u >= 0 and free[u] and not removed[u] and not queued[u] and u != keep_a and u != keep_b:
                ring[(head + size) % n] = u
                queued[u] = True
                size += 1
    return removed


def simplicial_prune(d: np.ndarray, nb: np.ndarray, start: int, goal: int) -> np.ndarray:
    """The cells to remove (bool per flat cell) from move matrix ``d`` (inf: no move) with neighbour table ``nb``.

    ``start`` and ``goal`` (flat indices) are never removed. Obstacle cells have no moves and are not
    reported. See the module docstring for why the optimum is kept.
    """
    return _prune(d, nb, int(start), int(goal), DIRECTION_ROWS, DIRECTION_COLS, _OFFSET, _OPPOSITE)


def pruned_moves(d: np.ndarray, nb: np.ndarray, removed: np.ndarray) -> np.ndarray:
    """``d`` without the removed cells: their own moves and every move into them set to inf."""
    out = d.copy()
    out[removed] = np.inf
    into = np.where(nb >= 0, removed[np.maximum(nb, 0)], False)
    out[into] = np.inf
    return out
