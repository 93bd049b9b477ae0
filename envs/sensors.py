"""Range-finder rays and footprint clearance, marched over the occupancy grid with numba.

Both kernels work in the paper's frame (origin at the map's lower-left corner, y up, metres) and
treat every blocked cell as a solid square and the map's edge as a wall. Rays use an exact grid
traversal (Amanatides-Woo DDA), so a ray's range is the exact distance to the first cell square or
wall it meets. On a 20x20 map 16 rays of 5 m take about 1-2 us in all, where pymunk's
``segment_query_first`` costs about 3 us per ray (see ``scripts/bench_env.py``).

Moving obstacles (:mod:`envs.dynamic`) reach the kernels as an ``(M, 7)`` float array, one row per
obstacle: ``x, y, kind, a, b, cos, sin`` with kind 0 a disc of radius ``a`` and kind 1 a rectangle of
half-length ``a`` and half-width ``b`` whose long axis points along ``(cos, sin)``. Rays stop at the
first disc or rectangle as exactly as at a cell square; with ``M = 0`` every range is the grid's.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from agv_aco.core.footprint import rect_corners


@numba.njit(cache=True)
def _ray(occ: np.ndarray, l: float, x: float, y: float, dx: float, dy: float, max_range: float) -> float:
    h, w = occ.shape
    u, v = x / l, y / l  # grid units: u along columns, v along rows counted from the bottom
    i, j = int(math.floor(u)), int(math.floor(v))
    if i < 0 or i >= w or j < 0 or j >= h or occ[h - 1 - j, i]:
        return 0.0
    inf = np.inf
    if dx > 0.0:
        step_i, t_max_x, t_dx = 1, (i + 1 - u) / dx, 1.0 / dx
    elif dx < 0.0:
        step_i, t_max_x, t_dx = -1, (u - i) / -dx, -1.0 / dx
    else:
        step_i, t_max_x, t_dx = 0, inf, inf
    if dy > 0.0:
        step_j, t_max_y, t_dy = 1, (j + 1 - v) / dy, 1.0 / dy
    elif dy < 0.0:
        step_j, t_max_y, t_dy = -1, (v - j) / -dy, -1.0 / dy
    else:
        step_j, t_max_y, t_dy = 0, inf, inf
    limit = max_range / l
    while True:
        if t_max_x < t_max_y:
            t = t_max_x
            t_max_x += t_dx
            i += step_i
        else:
            t = t_max_y
            t_max_y += t_dy
            j += step_j
        if t >= limit:
            return max_range
        if i < 0 or i >= w or j < 0 or j >= h or occ[h - 1 - j, i]:
            return t * l


#: an empty obstacle array: rays and clearances see only the grid
NO_OBSTACLES = np.zeros((0, 7))


@numba.njit(cache=True)
def _ray_obstacles(obst: np.ndarray, x: float, y: float, dx: float, dy: float, best: float) -> float:
    """The least of ``best`` and the distance along the ray (x, y) + t (dx, dy), |d| = 1, to an obstacle of ``obst``."""
    for m in range(obst.shape[0]):
        ox, oy = x - obst[m, 0], y - obst[m, 1]
        if obst[m, 2] == 0.0:  # disc: |o + t d|^2 = r^2
            r = obst[m, 3]
            b = ox * dx + oy * dy
            c = ox * ox + oy * oy - r * r
            if c <= 0.0:
                return 0.0
            disc = b * b - c
            if b < 0.0 and disc >= 0.0:
                t = -b - math.sqrt(disc)
                if t < best:
                    best = t
        else:  # rectangle: slabs in its own frame
            ca, sa = obst[m, 5], obst[m, 6]
            px, py = ca * ox + sa * oy, -sa * ox + ca * oy
            qx, qy = ca * dx + sa * dy, -sa * dx + ca * dy
            t0, t1 = 0.0, best
            hit = True
            for axis in range(2):
                p, q, half = (px, qx, obst[m, 3]) if axis == 0 else (py, qy, obst[m, 4])
                if abs(q) < 1e-12:
                    if p < -half or p > half:
                        hit = False
                        break
                else:
                    ta, tb = (-half - p) / q, (half - p) / q
                    if ta > tb:
                        ta, tb = tb, ta
                    t0, t1 = max(t0, ta), min(t1, tb)
                    if t0 > t1:
                        hit = False
                        break
            if hit and t0 < best:
                best = t0
    return best


@numba.njit(cache=True)
def cast_rays_obstacles_into(occ: np.ndarray, l: float, x: float, y: float, heading: float, angles: np.ndarray,
                             max_range: float, obst: np.ndarray, out: np.ndarray) -> None:
    """Like :func:`cast_rays_into`, the rays also stopping at the moving obstacles ``obst`` ((M, 7), see above)."""
    for k in range(angles.shape[0]):
        a = heading + angles[k]
        dx, dy = math.cos(a), math.sin(a)
        out[k] = _ray_obstacles(obst, x, y, dx, dy, _ray(occ, l, x, y, dx, dy, max_range))


def cast_rays_obstacles(occ: np.ndarray, l: float, x: float, y: float, heading: float, angles: np.ndarray,
                        max_range: float, obst: np.ndarray) -> np.ndarray:
    """Ranges (m) of rays from (x, y) at ``heading + angles`` to the first cell square, wall or moving obstacle."""
    out = np.empty(len(angles))
    cast_rays_obstacles_into(occ, float(l), float(x), float(y), float(heading), np.asarray(angles, dtype=np.float64),
                             float(max_range), np.ascontiguousarray(obst, dtype=np.float64).reshape(-1, 7), out)
    return out


@numba.njit(cache=True)
def cast_rays_into(occ: np.ndarray, l: float, x: float, y: float, heading: float, angles: np.ndarray,
                   max_range: float, out: np.ndarray) -> None:
    """Fill ``out[k]`` with the range (m, capped at ``max_range``) of the ray at ``heading + angles[k]``."""
    for k in range(angles.shape[0]):
        a = heading + angles[k]
        out[k] = _ray(occ, l, x, y, math.cos(a), math.sin(a), max_range)


def cast_rays(occ: np.ndarray, l: float, x: float, y: float, heading: float, angles: np.ndarray,
              max_range: float) -> np.ndarray:
    """Ranges (m) of rays from (x, y) at ``heading + angles`` to the first obstacle square or wall."""
    out = np.empty(len(angles))
    cast_rays_into(occ, float(l), float(x), float(y), float(heading), np.asarray(angles, dtype=np.float64),
                   float(max_range), out)
    return out


@numba.njit(cache=True)
def _seg_point_dist(ax: float, ay: float, bx: float, by: float, px: float, py: float) -> float:
    ex, ey = bx - ax, by - ay
    ee = ex * ex + ey * ey
    t = 0.0 if ee == 0.0 else ((px - ax) * ex + (py - ay) * ey) / ee
    t = min(1.0, max(0.0, t))
    qx, qy = ax + t * ex - px, ay + t * ey - py
    return math.sqrt(qx * qx + qy * qy)


@numba.njit(cache=True)
def _rect_box_dist(cx: np.ndarray, cy: np.ndarray, ux: float, uy: float, hl: float, hw: float,
                   x0: float, y0: float, x1: float, y1: float, px: float, py: float) -> float:
    """Distance between the rotated rectangle (corners cx, cy; centre px, py; axis u) and a box."""
    # separating-axis overlap test: box axes, then the rectangle's two axes
    if cx.max() <= x0 or cx.min() >= x1 or cy.max() <= y0 or cy.min() >= y1:
        overlap = False
    else:
        overlap = True
        bx = np.array([x0, x1, x1, x0])
        by = np.array([y0, y0, y1, y1])
        for axis in range(2):
            ax, ay = (ux, uy) if axis == 0 else (-uy, ux)
            half = hl if axis == 0 else hw
            c = px * ax + py * ay
            lo, hi = np.inf, -np.inf
            for k in range(4):
                p = bx[k] * ax + by[k] * ay
                lo, hi = min(lo, p), max(hi, p)
            if hi <= c - half or lo >= c + half:
                overlap = False
                break
    if overlap:
        return 0.0
    best = np.inf
    for k in range(4):  # rectangle corners to the box
        dx = max(x0 - cx[k], 0.0, cx[k] - x1)
        dy = max(y0 - cy[k], 0.0, cy[k] - y1)
        best = min(best, math.sqrt(dx * dx + dy * dy))
    for k in range(4):  # box corners to the rectangle's edges
        qx = x0 if k == 0 or k == 3 else x1
        qy = y0 if k < 2 else y1
        for e in range(4):
            n = (e + 1) % 4
            best = min(best, _seg_point_dist(cx[e], cy[e], cx[n], cy[n], qx, qy))
    return best


@numba.njit(cache=True)
def footprint_clearance(occ: np.ndarray, l: float, x: float, y: float, heading: float, length: float,
                        width: float) -> float:
    """Distance (m) from the AGV's rectangle (centre x, y) to the nearest obstacle square or wall (0 if touching)."""
    h, w = occ.shape
    ux, uy = math.cos(heading), math.sin(heading)
    hl, hw = 0.5 * length, 0.5 * width
    cx, cy = rect_corners(x, y, ux, uy, hl, hw)
    best = np.inf
    for k in range(4):  # walls
        best = min(best, cx[k], w * l - cx[k], cy[k], h * l - cy[k])
    if best <= 0.0:
        return 0.0
    radius_ext = math.sqrt(hl * hl + hw * hw)
    col = int(math.floor(x / l))
    row = int(h - 1 - math.floor(y / l))
    max_r = max(h, w)
    for radius in range(max_r + 1):
        if (radius - 1) * l - radius_ext >= best:
            break
        for r in range(row - radius, row + radius + 1):
            if r < 0 or r >= h:
                continue
            edge_row = r == row - radius or r == row + radius
            step = 1 if edge_row else 2 * radius
            c = col - radius
            while c <= col + radius:
                if 0 <= c < w and occ[r, c]:
                    x0, x1 = c * l, (c + 1) * l
                    y0, y1 = (h - 1 - r) * l, (h - r) * l
                    d = _rect_box_dist(cx, cy, ux, uy, hl, hw, x0, y0, x1, y1, x, y)
                    if d < best:
                        best = d
                if step == 0:
                    break
                c += step
        if best <= 0.0:
            return 0.0
    return best


@numba.njit(cache=True)
def _point_rect_dist(px: float, py: float, x: float, y: float, ux: float, uy: float, hl: float, hw: float) -> float:
    dx, dy = px - x, py - y
    a, b = abs(ux * dx + uy * dy), abs(-uy * dx + ux * dy)
    ex, ey = max(a - hl, 0.0), max(b - hw, 0.0)
    return math.sqrt(ex * ex + ey * ey)


@numba.njit(cache=True)
def _rect_rect_dist(x1: float, y1: float, u1x: float, u1y: float, hl1: float, hw1: float,
                    x2: float, y2: float, u2x: float, u2y: float, hl2: float, hw2: float) -> float:
    """Distance between two rotated rectangles (0 when they overlap), by separating axes then corner-edge distances."""
    c1x, c1y = rect_corners(x1, y1, u1x, u1y, hl1, hw1)
    c2x, c2y = rect_corners(x2, y2, u2x, u2y, hl2, hw2)
    separated = False
    for axis in range(4):
        if axis == 0:
            ax, ay = u1x, u1y
        elif axis == 1:
            ax, ay = -u1y, u1x
        elif axis == 2:
            ax, ay = u2x, u2y
        else:
            ax, ay = -u2y, u2x
        lo1, hi1, lo2, hi2 = np.inf, -np.inf, np.inf, -np.inf
        for k in range(4):
            p1 = c1x[k] * ax + c1y[k] * ay
            p2 = c2x[k] * ax + c2y[k] * ay
            lo1, hi1, lo2, hi2 = min(lo1, p1), max(hi1, p1), min(lo2, p2), max(hi2, p2)
        if hi1 <= lo2 or hi2 <= lo1:
            separated = True
            break
    if not separated:
        return 0.0
    best = np.inf
    for k in range(4):
        best = min(best, _point_rect_dist(c1x[k], c1y[k], x2, y2, u2x, u2y, hl2, hw2))
        best = min(best, _point_rect_dist(c2x[k], c2y[k], x1, y1, u1x, u1y, hl1, hw1))
    return best


@numba.njit(cache=True)
def obstacle_clearance(x: float, y: float, heading: float, length: float, width: float, obst: np.ndarray) -> float:
    """Distance (m) from the AGV's rectangle to the nearest moving obstacle of ``obst`` (0 touching, inf if none)."""
    ux, uy = math.cos(heading), math.sin(heading)
    hl, hw = 0.5 * length, 0.5 * width
    best = np.inf
    for m in range(obst.shape[0]):
        if obst[m, 2] == 0.0:
            d = _point_rect_dist(obst[m, 0], obst[m, 1], x, y, ux, uy, hl, hw) - obst[m, 3]
        else:
            d = _rect_rect_dist(x, y, ux, uy, hl, hw, obst[m, 0], obst[m, 1], obst[m, 5], obst[m, 6], obst[m, 3],
                                obst[m, 4])
        best = min(best, max(0.0, d))
    return best


def footprint_corners(x: float, y: float, heading: float, length: float, width: float) -> np.ndarray:
    """(4, 2) corners of the AGV rectangle (front-left, rear-left, rear-right, front-right)."""
    ux, uy = math.cos(heading), math.sin(heading)
    hl, hw = 0.5 * length, 0.5 * width
    out = np.empty((4, 2))
    for k, (sl, sw) in enumerate(((hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw))):
        out[k] = (x + sl * ux - sw * uy, y + sl * uy + sw * ux)
    return out


@numba.njit(cache=True)
def body_points_into(out: np.ndarray, points: np.ndarray, first: int, x: float, y: float, heading: float,
                     clip: float) -> None:
    """Fill ``out`` with (x, y) pairs: ``points[first + j]`` (the last point once past the end) in the body frame at
    (x, y, heading), each shortened to ``clip`` m at most (the goal and waypoint parts of the observation)."""
    c, s = math.cos(heading), math.sin(heading)
    n = points.shape[0]
    for j in range(out.shape[0] // 2):
        i = min(first + j, n - 1)
        dx, dy = points[i, 0] - x, points[i, 1] - y
        bx, by = c * dx + s * dy, -s * dx + c * dy
        norm = math.sqrt(bx * bx + by * by)
        if norm > clip:
            bx, by = bx * clip / norm, by * clip / norm
        out[2 * j], out[2 * j + 1] = bx, by


@numba.njit(cache=True)
def clip_into(obs: np.ndarray, low: np.ndarray, high: np.ndarray) -> None:
    """Clip ``obs`` to ``[low, high]`` element by element, in place."""
    for i in range(obs.shape[0]):
        obs[i] = min(high[i], max(low[i], obs[i]))
