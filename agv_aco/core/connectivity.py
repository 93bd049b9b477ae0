"""Connectivity over a move matrix: the one flood fill (reachability, connected regions, the largest region).

Every question "can the AGV get from here to there" is asked of a move matrix ``D`` (see
:mod:`agv_aco.core.moves`), so it is answered under the same rules the planners plan under. Under the
forbidden grid, 8-connected moves reach exactly the 4-connected free region.
"""

from __future__ import annotations

import numba
import numpy as np

from agv_aco.core.grid import Cell, GridMap
from agv_aco.core.moves import neighbour_table, step_matrix


@numba.njit(cache=True)
def _flood(d: np.ndarray, nb: np.ndarray, start: int, label: np.ndarray, mark: int, goal: int) -> int:
    """Breadth-first search from ``start`` over the allowed moves of ``d``, writing ``mark`` into ``label``.

    Stops early when ``goal`` (>= 0) is reached; returns how many cells got the mark.
    """
    queue = np.empty(d.shape[0], dtype=np.int64)
    head, tail = 0, 1
    queue[0] = start
    label[start] = mark
    while head < tail:
        u = queue[head]
        head += 1
        if u == goal:
            return tail
        for k in range(8):
            if d[u, k] < np.inf:
                v = nb[u, k]
                if label[v] < 0:
                    label[v] = mark
                    queue[tail] = v
                    tail += 1
    return tail


@numba.njit(cache=True)
def _components(d: np.ndarray, nb: np.ndarray, free: np.ndarray) -> tuple[np.ndarray, int, int]:
    """Label every free cell with its component (in row-major order of first cells); the largest (first on ties)."""
    n = d.shape[0]
    label = np.full(n, -1, dtype=np.int64)
    best, best_n, n_lab = -1, 0, 0
    for i in range(n):
        if not free[i] or label[i] >= 0:
            continue
        count = _flood(d, nb, i, label, n_lab, -1)
        if count > best_n:
            best, best_n = n_lab, count
        n_lab += 1
    return label, best, n_lab


def reachable(d: np.ndarray, nb: np.ndarray, start: int, goal: int) -> bool:
    """Can flat cell ``goal`` be reached from ``start`` by the allowed moves of ``d``?"""
    label = np.full(d.shape[0], -1, dtype=np.int64)
    _flood(d, nb, int(start), label, 0, int(goal))
    return bool(label[int(goal)] >= 0)


def connected(grid: GridMap, start: Cell, goal: Cell, corner_cutting: bool = False) -> bool:
    """Are two free cells connected under the given corner rule?"""
    return reachable(step_matrix(grid, corner_cutting), neighbour_table(grid), grid.index(start), grid.index(goal))


def connected_region(grid: GridMap, cell: Cell, corner_cutting: bool = False) -> np.ndarray:
    """Boolean (H, W) mask of the free cells reachable from ``cell``."""
    label = np.full(grid.n_cells, -1, dtype=np.int64)
    _flood(step_matrix(grid, corner_cutting), neighbour_table(grid), grid.index(cell), label, 0, -1)
    return (label >= 0).reshape(grid.shape)


def region_labels(grid: GridMap, corner_cutting: bool = False) -> np.ndarray:
    """(H*W,) int64 connected-region label of every cell, -1 on obstacles; regions are numbered in row-major order
    of their first cell. Without corner cutting, 8-connected moves give the same regions as 4-connected ones."""
    return _components(step_matrix(grid, corner_cutting), neighbour_table(grid), ~grid.occupancy.ravel())[0]


def largest_region(grid: GridMap, corner_cutting: bool = False) -> np.ndarray:
    """Boolean (H, W) mask of the largest connected free region (the first in row-major order on ties)."""
    free = ~grid.occupancy.ravel()
    label, best, _ = _components(step_matrix(grid, corner_cutting), neighbour_table(grid), free)
    if best < 0:
        raise ValueError(f"map {grid.name or grid!r} has no free cell")
    return (label == best).reshape(grid.shape)
