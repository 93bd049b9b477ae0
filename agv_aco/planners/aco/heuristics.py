"""Heuristic matrices eta (H*W x 8) of the ant colony planners: eq. 2's 1/d_ij, a goal variant, eq. 10 and its repair.

Every form is static per directed edge ``(i, k)``: D_max and D_min of eq. 10 are the largest and
smallest finite entries of row i of the move matrix D (eq. 11, built "to facilitate the heuristic
function calculation"). Distances are Euclidean between cell centres in map units.

* ``basic``: eta = 1 / d_ij (the paper's basic ACO).
* ``goal``: eta = 1 / d_je (what many public MATLAB codes use for "basic" ACO).
* ``literal``: eq. 10 as printed, eta = d_se (D_max - d_ij) / (d_je (D_max - D_min + 0.01)(omega d_ij + lambda d_je)),
  with guard (c): a row whose allowed steps all have one length gets phi = 1 instead of 0. It still
  gives eta = 0 to every diagonal that has a straight alternative (flaw (b)); that is the point of
  measuring it.
* ``repaired``: the same structure with the amplification taken over F_ij = d_ij + d_je (the
  straight-line length of going on via j) and floored by D_min, so the best candidate gets phi = 1,
  the worst D_min / (F_max - F_min + D_min) > 0, and no diagonal is zeroed:
  eta = (d_se / d_je) * (F_max - F_ij + D_min) / (F_max - F_min + D_min) / (omega d_ij + lambda d_je).
* ``progress`` (made for ``aco-plus``, not in the paper): eta = exp(-(d_ij + h_j - h_i) / l), where h is the
  octile distance to the goal and l the cell size: 1 for a step that keeps an octile-optimal course,
  exp(-2 sqrt 2) at worst. Unlike eq. 10 its contrast between neighbours does not fade with the distance
  to the goal, so it stays directive on 256x256 maps (eq. 10's 1/(omega d_ij + lambda d_je) differs by
  under 1% between neighbours 300 cells away).

Guard (a) (j = goal, d_je = 0) is not in the matrix: the planner steps onto the goal whenever it is an
allowed move for the goal-aware forms (``goal``, ``literal``, ``repaired``); their goal entries are 1.
"""

from __future__ import annotations

import numpy as np

from agv_aco.core.grid import DIRECTION_OFFSETS, GridMap

HEURISTICS: tuple[str, ...] = ("basic", "goal", "literal", "repaired", "progress")
#: Heuristics that know the goal and so step onto it when it is an allowed move (guard (a)).
GOAL_AWARE = frozenset({"goal", "literal", "repaired", "progress"})


def _geometry(grid: GridMap, goal: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Distance d_je of every edge's target j to the goal, and a mask of edges whose target is the goal."""
    h, w, l = grid.height, grid.width, grid.cell_size
    rows, cols = np.divmod(np.arange(h * w), w)
    tr = rows[:, None] + DIRECTION_OFFSETS[None, :, 0]
    tc = cols[:, None] + DIRECTION_OFFSETS[None, :, 1]
    d_je = np.hypot(tr - goal[0], tc - goal[1]) * l
    return d_je, (tr == goal[0]) & (tc == goal[1])


def heuristic_matrix(grid: GridMap, d: np.ndarray, start: tuple[int, int], goal: tuple[int, int], kind: str,
                     omega: float = 27.0, lam: float = 27.0) -> np.ndarray:
    """eta for every allowed edge of the move matrix ``d`` (0 on disallowed edges)."""
    if kind not in HEURISTICS:
        raise ValueError(f"heuristic must be one of {HEURISTICS}, got {kind!r}")
    allowed = np.isfinite(d)
    d_ij = np.where(allowed, d, 1.0)
    d_je, at_goal = _geometry(grid, goal)
    d_je_safe = np.where(at_goal, 1.0, d_je)
    if kind == "basic":
        eta = 1.0 / d_ij
    elif kind == "goal":
        eta = 1.0 / d_je_safe
    elif kind == "progress":
        eta = _progress(grid, d_ij, goal)
    else:
        with np.errstate(invalid="ignore", divide="ignore"):
            eta = _eq10(grid, d, allowed, d_ij, d_je, d_je_safe, start, goal, kind, omega, lam)
    eta = np.where(at_goal, 1.0, eta)
    return np.where(allowed, eta, 0.0)


def _octile(dr: np.ndarray, dc: np.ndarray) -> np.ndarray:
    """Octile distance (in cells) of the offsets ``dr``, ``dc``."""
    a, b = np.abs(dr), np.abs(dc)
    return np.maximum(a, b) + (np.sqrt(2.0) - 1.0) * np.minimum(a, b)


def octile_to_goal(grid: GridMap, goal: tuple[int, int]) -> np.ndarray:
    """The octile distance of every cell (flat) to ``goal`` in map units: a lower bound of any path's length left."""
    rows, cols = np.divmod(np.arange(grid.height * grid.width), grid.width)
    return _octile(rows - goal[0], cols - goal[1]) * grid.cell_size


def _progress(grid: GridMap, d_ij: np.ndarray, goal: tuple[int, int]) -> np.ndarray:
    """exp(-(d_ij + h_j - h_i) / l) with h the octile distance to the goal (see the module docstring)."""
    w, l = grid.width, grid.cell_size
    rows, cols = np.divmod(np.arange(grid.height * w), w)
    h_i = _octile(rows - goal[0], cols - goal[1])[:, None]
    h_j = _octile(rows[:, None] + DIRECTION_OFFSETS[None, :, 0] - goal[0],
                  cols[:, None] + DIRECTION_OFFSETS[None, :, 1] - goal[1])
    return np.exp(-np.maximum(d_ij / l + h_j - h_i, 0.0))


def _eq10(grid, d, allowed, d_ij, d_je, d_je_safe, start, goal, kind, omega, lam) -> np.ndarray:
    """Eq. 10, literal or repaired (rows without allowed moves give nan, masked by the caller)."""
    d_se = float(np.hypot(start[0] - goal[0], start[1] - goal[1]) * grid.cell_size)
    q = d_se / d_je_safe
    big = np.where(allowed, d, -np.inf).max(axis=1, keepdims=True)
    small = np.where(allowed, d, np.inf).min(axis=1, keepdims=True)
    if kind == "literal":
        phi = (big - d_ij) / (big - small + 0.01)
        phi = np.where(big == small, 1.0, phi)  # guard (c)
    else:
        f = d_ij + d_je
        f_max = np.where(allowed, f, -np.inf).max(axis=1, keepdims=True)
        f_min = np.where(allowed, f, np.inf).min(axis=1, keepdims=True)
        phi = (f_max - f + small) / (f_max - f_min + small)
    return q * phi / (omega * d_ij + lam * d_je)
