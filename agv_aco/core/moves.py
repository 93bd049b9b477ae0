"""Move rules: the forbidden-grid rule, dead-corner labels and the step-length matrix D (eq. 11).

``D`` has one row per cell (flat index ``row * W + col``) and one column per direction label
(column k is label k + 1, see :mod:`agv_aco.core.grid`): the step length ``l`` for a straight step,
``sqrt(2) * l`` for a diagonal one, and ``inf`` for a move that is not allowed.

* Forbidden grid (``corner_cutting=False``, the default and the paper's rule): a diagonal step is
  allowed only when both cells beside it are free, so paths never touch an obstacle corner. This is
  the MovingAI benchmark rule. With ``corner_cutting=True`` a diagonal step only needs a free target.
* Dead corners: the move i -> j is removed when j is not the goal and every allowed step out of j,
  other than back to i, lands in a cell that i may step to directly. By the triangle inequality the
  direct step is never longer, so no shortest path is lost. ``"single"`` applies the rule once to
  the unpruned graph (the paper's one extra layer); ``"fixpoint"`` repeats it until nothing changes,
  which also prunes dead-end corridors.
"""

from __future__ import annotations

from typing import Any, Literal

import numba
import numpy as np

from agv_aco.core.grid import DIRECTION_COLS, DIRECTION_ROWS, SQRT2, GridMap
from agv_aco.validate import check_bool, check_cell, check_choice, show

DeadCorners = Literal["none", "single", "fixpoint"]
DEAD_CORNER_MODES: tuple[str, ...] = ("none", "single", "fixpoint")


@numba.njit(cache=True)
def _neighbour_table(h: int, w: int, dr: np.ndarray, dc: np.ndarray) -> np.ndarray:
    nb = np.full((h * w, 8), -1, dtype=np.int64)
    for r in range(h):
        for c in range(w):
            for k in range(8):
                rr, cc = r + dr[k], c + dc[k]
                if 0 <= rr < h and 0 <= cc < w:
                    nb[r * w + c, k] = rr * w + cc
    return nb


@numba.njit(cache=True)
def _step_matrix(occ: np.ndarray, cell_size: float, corner_cutting: bool, dr: np.ndarray, dc: np.ndarray) -> np.ndarray:
    h, w = occ.shape
    d = np.full((h * w, 8), np.inf)
    for r in range(h):
        for c in range(w):
            if occ[r, c]:
                continue
            for k in range(8):
                rr, cc = r + dr[k], c + dc[k]
                if rr < 0 or rr >= h or cc < 0 or cc >= w or occ[rr, cc]:
                    continue
                if k % 2 == 0:  # diagonal (labels 1, 3, 5, 7)
                    if not corner_cutting and (occ[r, cc] or occ[rr, c]):
                        continue
                    d[r * w + c, k] = SQRT2 * cell_size
                else:
                    d[r * w + c, k] = cell_size
    return d


@numba.njit(cache=True)
def _is_dead(d: np.ndarray, nb: np.ndarray, i: int, j: int, goal: int) -> bool:
    """True when every allowed exit of j, other than back to i, lands where i steps directly."""
    if j == goal:
        return False
    for l in range(8):
        if not np.isfinite(d[j, l]):
            continue
        m = nb[j, l]
        if m == i:
            continue
        direct = False
        for k in range(8):
            if nb[i, k] == m and np.isfinite(d[i, k]):
                direct = True
                break
        if not direct:
            return False
    return True


@numba.njit(cache=True)
def _prune_dead_corners(d: np.ndarray, nb: np.ndarray, goal: int, fixpoint: bool) -> np.ndarray:
    out = d.copy()
    n = d.shape[0]
    if not fixpoint:  # one simultaneous pass judged on the unpruned graph
        for i in range(n):
            for k in range(8):
                if np.isfinite(d[i, k]) and _is_dead(d, nb, i, nb[i, k], goal):
                    out[i, k] = np.inf
        return out
    changed = True
    while changed:
        changed = False
        for i in range(n):
            for k in range(8):
                if np.isfinite(out[i, k]) and _is_dead(out, nb, i, nb[i, k], goal):
                    out[i, k] = np.inf
                    changed = True
    return out


def neighbour_table(grid: GridMap) -> np.ndarray:
    """(H*W, 8) flat index of each cell's neighbour per direction, -1 off the map."""
    return grid.cached(("neighbours",), lambda: _neighbour_table(grid.height, grid.width, DIRECTION_ROWS, DIRECTION_COLS))


def step_matrix(grid: GridMap, corner_cutting: bool = False) -> np.ndarray:
    """Eq. 11's matrix D (H*W x 8): step lengths of the allowed moves, ``inf`` elsewhere."""
    cc = check_bool("corner_cutting", corner_cutting)

    def make() -> np.ndarray:
        d = _step_matrix(grid.occupancy, grid.cell_size, cc, DIRECTION_ROWS, DIRECTION_COLS)
        d.setflags(write=False)
        return d

    return grid.cached(("steps", cc), make)


def goal_index(grid: GridMap, goal: Any) -> int:
    """The flat index of ``goal`` given as a ``(row, col)`` cell or a flat index (None: -1, no goal); a cell off the map
    or anything else is a ValueError naming it."""
    if goal is None:
        return -1
    if isinstance(goal, (int, np.integer)) and not isinstance(goal, (bool, np.bool_)):
        if not 0 <= int(goal) < grid.n_cells:
            raise ValueError(f"goal index {int(goal)} is off the map: a flat index is in 0..{grid.n_cells - 1} "
                             f"(or give the (row, col) cell)")
        return int(goal)
    if isinstance(goal, (tuple, list, np.ndarray)) and len(goal) == 2:
        r, c = check_cell("goal", tuple(goal))
        if not grid.in_bounds((r, c)):
            raise ValueError(f"goal {(r, c)} is off the map: rows 0..{grid.height - 1}, cols 0..{grid.width - 1}")
        return grid.index((r, c))
    raise ValueError(f"goal must be a (row, col) cell or a flat cell index, got {show(goal)}")


def move_matrix(
    grid: GridMap,
    corner_cutting: bool = False,
    dead_corners: DeadCorners = "none",
    goal: Any = None,
) -> np.ndarray:
    """D under the chosen rules; dead corners depend on the goal (a ``(row, col)`` cell or flat index), which is never
    pruned."""
    check_choice("dead_corners", dead_corners, DEAD_CORNER_MODES)
    g = goal_index(grid, goal)
    d = step_matrix(grid, corner_cutting)
    if dead_corners == "none":
        return d

    def make() -> np.ndarray:
        pruned = _prune_dead_corners(d, neighbour_table(grid), g, dead_corners == "fixpoint")
        pruned.setflags(write=False)
        return pruned

    return grid.cached(("moves", bool(corner_cutting), dead_corners, g), make)


def allowed_labels(grid: GridMap, cell: tuple[int, int], moves: np.ndarray) -> list[int]:
    """The direction labels (1..8) a cell may step along under ``moves`` (the paper's labels)."""
    i = grid.index(cell)
    return [k + 1 for k in range(8) if np.isfinite(moves[i, k])]


def count_removed(base: np.ndarray, pruned: np.ndarray) -> int:
    """How many allowed moves of ``base`` a pruning removed."""
    return int(np.sum(np.isfinite(base) & ~np.isfinite(pruned)))
