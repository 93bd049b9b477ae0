"""Oriented-footprint collision checks for continuous poses (x, y, yaw), with nav2's inscribed/circumscribed shortcut.

Frame: the grid frame (:mod:`agv_aco.core.poses`), x along columns, y up; the kernels take the occupancy
flipped so that row j covers ``y in [j l, (j + 1) l]``. A pose is clear when its footprint rectangle keeps
``margin`` from every obstacle square and the map edge. Per cell, a distance transform (scipy) gives
``lower``, a lower bound on the distance from the cell's centre to any obstacle square or the edge, and
``upper``, an upper bound. A pose whose cell says ``lower - offset >= R + margin`` (R: circumscribed radius)
is clear without looking further; one with ``upper + offset < width / 2 + margin`` (the inscribed disc touches
an obstacle) is blocked; only the rest run the exact rectangle-to-square test of :mod:`agv_aco.core.footprint`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from agv_aco.core.footprint import rect_box_distance, rect_clear
from agv_aco.core.grid import GridMap

HALF_DIAGONAL = math.sqrt(0.5)


@dataclass(frozen=True, eq=False)
class CollisionMap:
    """The arrays the kernels need for one map: flipped occupancy and the per-cell distance bounds (m)."""

    up: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    cell_size: float


def collision_map(grid: GridMap) -> CollisionMap:
    """The flipped occupancy and the distance bounds of ``grid`` (cached on the grid)."""

    def make() -> CollisionMap:
        from scipy.ndimage import distance_transform_edt

        up = np.ascontiguousarray(grid.occupancy[::-1])
        h, w = up.shape
        l = float(grid.cell_size)
        if up.any():
            d = distance_transform_edt(~up) * l  # centre to the nearest obstacle cell's centre
        else:
            d = np.full(up.shape, np.inf)
        jj, ii = np.mgrid[0:h, 0:w]
        edge = np.minimum.reduce([(ii + 0.5) * l, (w - ii - 0.5) * l, (jj + 0.5) * l, (h - jj - 0.5) * l])
        lower = np.minimum(np.maximum(d - HALF_DIAGONAL * l, 0.0), edge)
        upper = np.minimum(d, edge)
        lower[up] = 0.0
        upper[up] = 0.0
        return CollisionMap(up, np.ascontiguousarray(lower), np.ascontiguousarray(upper), l)

    return grid.cached(("kinematic-collision",), make)


@numba.njit(cache=True)
def pose_clear(up, lower, upper, l, x, y, c, s, a, b, radius, margin):
    """True when the rectangle centred (x, y) with axis (c, s), half sizes a (along) and b (across), keeps ``margin``."""
    h, w = up.shape
    if x < 0.0 or y < 0.0 or x >= w * l or y >= h * l:
        return False
    i = int(x / l)
    j = int(y / l)
    if up[j, i]:
        return False
    off = math.hypot(x - (i + 0.5) * l, y - (j + 0.5) * l)
    if lower[j, i] - off >= radius + margin:
        return True
    if upper[j, i] + off < b + margin:
        return False
    return rect_clear(up, l, x, y, c, s, a, b, margin)


@numba.njit(cache=True)
def nearest_block(up, l, x, y, c, s, a, b, margin):
    """The obstacle square (j, i) closest to the footprint at (x, y, c, s), and its distance (m); (-1, -1) for the edge."""
    h, w = up.shape
    reach = a + b + margin + 2 * l
    best = np.inf
    bj, bi = -1, -1
    j0, j1 = max(0, int((y - reach) / l)), min(h - 1, int((y + reach) / l))
    i0, i1 = max(0, int((x - reach) / l)), min(w - 1, int((x + reach) / l))
    for j in range(j0, j1 + 1):
        for i in range(i0, i1 + 1):
            if up[j, i]:
                d = rect_box_distance(x, y, c, s, a, b, i * l, j * l, (i + 1) * l, (j + 1) * l)
                if d < best:
                    best, bj, bi = d, j, i
    return bj, bi, best
