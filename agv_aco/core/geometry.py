"""Plane geometry on the grid: the cells of a straight line and the nearest point of a polyline."""

from __future__ import annotations

import numba
import numpy as np

from agv_aco.core.grid import Cell


def line_cells(a: Cell, b: Cell) -> list[Cell]:
    """The 8-connected cells of the straight line between the centres of ``a`` and ``b`` (both included)."""
    dr, dc = b[0] - a[0], b[1] - a[1]
    n = max(abs(dr), abs(dc))
    if n == 0:
        return [tuple(a)]
    t = np.arange(n + 1) / n
    rows = np.floor(a[0] + dr * t + 0.5).astype(int)
    cols = np.floor(a[1] + dc * t + 0.5).astype(int)
    return [(int(r), int(c)) for r, c in zip(rows, cols, strict=True)]


@numba.njit(cache=True)
def nearest_on_polyline(xy: np.ndarray, poly: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each point of ``xy`` (n, 2): distance to the polyline ``poly`` (m, 2) and the nearest point on it."""
    n = xy.shape[0]
    dist = np.empty(n)
    near = np.empty((n, 2))
    for i in range(n):
        px, py = xy[i, 0], xy[i, 1]
        best = np.inf
        bx, by = poly[0, 0], poly[0, 1]
        for m in range(max(1, poly.shape[0] - 1)):
            ax, ay = poly[m, 0], poly[m, 1]
            if poly.shape[0] == 1:
                cx, cy = ax, ay
            else:
                ux, uy = poly[m + 1, 0] - ax, poly[m + 1, 1] - ay
                uu = ux * ux + uy * uy
                t = 0.0 if uu == 0.0 else ((px - ax) * ux + (py - ay) * uy) / uu
                t = min(1.0, max(0.0, t))
                cx, cy = ax + t * ux, ay + t * uy
            v = (px - cx) ** 2 + (py - cy) ** 2
            if v < best:
                best = v
                bx, by = cx, cy
        dist[i] = np.sqrt(best)
        near[i, 0] = bx
        near[i, 1] = by
    return dist, near
