"""Headless numpy drawing of the grid world: cells, path, waypoints, goal, trajectory, the AGV and its rays.

:class:`SceneRenderer` is what the env draws with: the static layer (cells, grid lines, start, goal,
the path and its waypoints) is drawn once per episode, the driven trajectory is added segment by
segment to a pixel list, and each frame copies the static layer and stamps the moving parts with
vectorised numpy. Its frames are pixel for pixel those of :func:`draw_scene`, the plain reference
that draws everything every time (``tests/test_render.py`` checks both against frames saved from it).
"""

from __future__ import annotations

import math
import os
import sys

import numpy as np

from agv_aco.core.grid import Cell, GridMap
from envs.sensors import footprint_corners

Colour = tuple[int, int, int]

FREE = (245, 245, 245)
BLOCKED = (60, 60, 60)
GRID = (215, 215, 215)
PATH = (40, 110, 220)
NEXT = (255, 150, 0)
GOAL = (20, 170, 60)
START = (150, 200, 255)
TRACE = (160, 60, 200)
AGV = (220, 40, 40)
AGV_FRONT = (255, 220, 0)
RAY = (255, 120, 120)
PERSON = (230, 0, 200)  # moving obstacles: colours no static part of the scene uses
OTHER_AGV = (150, 90, 20)
_DISC_CORNERS = 16


def obstacle_polygons(obstacles: np.ndarray | None) -> list[tuple[np.ndarray, Colour]]:
    """World-frame polygons of the moving obstacles ((M, 7) rows x, y, kind, a, b, cos, sin): 16-gons and rectangles."""
    out: list[tuple[np.ndarray, Colour]] = []
    if obstacles is None:
        return out
    ang = np.linspace(0.0, 2.0 * math.pi, _DISC_CORNERS, endpoint=False)
    for x, y, kind, a, b, c, s in np.asarray(obstacles, dtype=float).reshape(-1, 7):
        if kind == 0.0:
            out.append((np.column_stack((x + a * np.cos(ang), y + a * np.sin(ang))), PERSON))
        else:
            out.append((footprint_corners(x, y, math.atan2(s, c), 2.0 * a, 2.0 * b), OTHER_AGV))
    return out


class Canvas:
    """An RGB image of an H x W grid with ``px`` pixels per cell and drawing in the paper's frame."""

    def __init__(self, occupancy: np.ndarray, cell_size: float, px: int):
        h, w = occupancy.shape
        self.h, self.w, self.l, self.px = h, w, float(cell_size), int(px)
        big = np.kron(occupancy.astype(np.uint8), np.ones((self.px, self.px), dtype=np.uint8)).astype(bool)
        img = np.empty((h * self.px, w * self.px, 3), dtype=np.uint8)
        img[:] = FREE
        if self.px >= 6:
            img[:: self.px, :] = GRID
            img[:, :: self.px] = GRID
        img[big] = BLOCKED
        self.img = img

    def to_px(self, xy: np.ndarray) -> np.ndarray:
        """(N, 2) world points -> (N, 2) float pixel (col, row) coordinates."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        return np.column_stack((xy[:, 0] / self.l * self.px, (self.h - xy[:, 1] / self.l) * self.px))

    def _stamp(self, cols: np.ndarray, rows: np.ndarray, colour: Colour, radius: int) -> None:
        H, W = self.img.shape[:2]
        c0, r0 = np.floor(cols).astype(int), np.floor(rows).astype(int)
        for dr in range(-radius, radius + 1):
            for dc in range(-radius, radius + 1):
                if dr * dr + dc * dc > radius * radius + radius:
                    continue
                r, c = r0 + dr, c0 + dc
                ok = (r >= 0) & (r < H) & (c >= 0) & (c < W)
                self.img[r[ok], c[ok]] = colour

    def polyline(self, xy: np.ndarray, colour: Colour, radius: int = 1) -> None:
        """Draw the segments joining consecutive world points."""
        p = self.to_px(xy)
        if len(p) == 0:
            return
        if len(p) == 1:
            self._stamp(p[:, 0], p[:, 1], colour, radius)
            return
        seg = np.diff(p, axis=0)
        n = np.maximum(2, np.ceil(np.hypot(seg[:, 0], seg[:, 1]) * 2).astype(int))
        pts = [p[k] + np.linspace(0.0, 1.0, n[k])[:, None] * seg[k] for k in range(len(seg))]
        q = np.concatenate(pts)
        self._stamp(q[:, 0], q[:, 1], colour, radius)

    def dots(self, xy: np.ndarray, colour: Colour, radius: int = 2) -> None:
        """Draw a filled disc of ``radius`` pixels at each world point."""
        p = self.to_px(xy)
        if len(p):
            self._stamp(p[:, 0], p[:, 1], colour, radius)

    def polygon(self, xy: np.ndarray, colour: Colour) -> None:
        """Fill a convex polygon given by its world-frame corners (either orientation)."""
        p = self.to_px(xy)
        H, W = self.img.shape[:2]
        c0, c1 = max(0, int(np.floor(p[:, 0].min()))), min(W, int(np.ceil(p[:, 0].max())) + 1)
        r0, r1 = max(0, int(np.floor(p[:, 1].min()))), min(H, int(np.ceil(p[:, 1].max())) + 1)
        if c0 >= c1 or r0 >= r1:
            return
        cc, rr = np.meshgrid(np.arange(c0, c1) + 0.5, np.arange(r0, r1) + 0.5)
        inside_pos = np.ones(cc.shape, dtype=bool)
        inside_neg = np.ones(cc.shape, dtype=bool)
        for k in range(len(p)):
            a, b = p[k], p[(k + 1) % len(p)]
            cross = (b[0] - a[0]) * (rr - a[1]) - (b[1] - a[1]) * (cc - a[0])
            inside_pos &= cross >= 0
            inside_neg &= cross <= 0
        mask = inside_pos | inside_neg
        self.img[r0:r1, c0:c1][mask] = colour

    def square(self, centre_xy: tuple[float, float], half: float, colour: Colour) -> None:
        """A filled axis-aligned square of half-size ``half`` (m) at a world point."""
        x, y = centre_xy
        self.polygon(np.array([(x - half, y - half), (x + half, y - half), (x + half, y + half), (x - half, y + half)]),
                     colour)


def draw_scene(grid: GridMap, start: Cell, goal_xy: tuple[float, float], waypoints: np.ndarray | None, next_index: int,
               n_next: int, trace: np.ndarray, pose: tuple[float, float, float] | None, rays: np.ndarray | None,
               angles: np.ndarray, footprint: tuple[float, float], px: int, obstacles: np.ndarray | None = None) -> np.ndarray:
    """One rgb frame: start, goal, the path with its next ``n_next`` waypoints, the trace, the rays, the moving
    obstacles and the AGV."""
    cv = Canvas(grid.occupancy, grid.cell_size, px)
    l = grid.cell_size
    cv.square(grid.centre(start), 0.3 * l, START)
    cv.square(goal_xy, 0.3 * l, GOAL)
    if waypoints is not None:
        cv.polyline(waypoints, PATH, 1)
        cv.dots(waypoints, PATH, 2)
        i0 = min(next_index, len(waypoints) - 1)
        cv.dots(waypoints[i0:i0 + n_next], NEXT, 3)
    cv.polyline(trace, TRACE, 0)
    if pose is not None:
        x, y, th = pose
        length, width = footprint
        if rays is not None:
            ends = np.column_stack((x + rays * np.cos(th + angles), y + rays * np.sin(th + angles)))
            for e in ends:
                cv.polyline(np.array([(x, y), e]), RAY, 0)
        for poly, colour in obstacle_polygons(obstacles):
            cv.polygon(poly, colour)
        cv.polygon(footprint_corners(x, y, th, length, width), AGV)
        front = footprint_corners(x + 0.4 * length * math.cos(th), y + 0.4 * length * math.sin(th), th, 0.2 * length,
                                  0.8 * width)
        cv.polygon(front, AGV_FRONT)
    return cv.img


def has_display() -> bool:
    """Whether a window can open: always on macOS and Windows; on Linux and others, DISPLAY or WAYLAND_DISPLAY is set."""
    if sys.platform == "darwin" or sys.platform.startswith("win"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _disc(radius: int) -> tuple[np.ndarray, np.ndarray]:
    """Row and column offsets of :meth:`Canvas._stamp`'s disc of ``radius`` pixels."""
    offs = [(dr, dc) for dr in range(-radius, radius + 1) for dc in range(-radius, radius + 1)
            if dr * dr + dc * dc <= radius * radius + radius]
    a = np.array(offs, dtype=np.int64).reshape(-1, 2)
    return a[:, 0], a[:, 1]


_DISCS = {r: _disc(r) for r in range(4)}


def _stamp_flat(cols: np.ndarray, rows: np.ndarray, radius: int, H: int, W: int) -> np.ndarray:
    """Flat pixel indices of :meth:`Canvas._stamp` on an H x W image (the same pixels, unordered)."""
    dr, dc = _DISCS[radius] if radius in _DISCS else _disc(radius)
    r = np.floor(rows).astype(np.int64)[:, None] + dr[None, :]
    c = np.floor(cols).astype(np.int64)[:, None] + dc[None, :]
    ok = (r >= 0) & (r < H) & (c >= 0) & (c < W)
    return (r[ok] * W + c[ok]).ravel()


def _segment_points(p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
    """The sample points :meth:`Canvas.polyline` stamps along the pixel segments p0[k] -> p1[k]."""
    seg = p1 - p0
    n = np.maximum(2, np.ceil(np.hypot(seg[:, 0], seg[:, 1]) * 2).astype(int))
    pts = [p0[k] + np.linspace(0.0, 1.0, n[k])[:, None] * seg[k] for k in range(len(seg))]
    return np.concatenate(pts) if pts else np.empty((0, 2))


class TraceLayer:
    """The pixels of a driven trace, taken in piece by piece as the episode runs: :meth:`Canvas.polyline`'s pixels."""

    def __init__(self, grid: GridMap, px: int, radius: int = 0):
        self.h, self.l, self.px, self.radius = grid.shape[0], float(grid.cell_size), int(px), int(radius)
        self.H, self.W = grid.shape[0] * self.px, grid.shape[1] * self.px
        self._mask = np.zeros(self.H * self.W, dtype=bool)
        self._idx: list[np.ndarray] = []
        self._cache: np.ndarray | None = np.empty(0, dtype=np.int64)
        self._n = 0  # trace points taken in
        self._last: np.ndarray | None = None  # pixel coordinates of the last point taken in

    def to_px(self, xy: np.ndarray) -> np.ndarray:
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        return np.column_stack((xy[:, 0] / self.l * self.px, (self.h - xy[:, 1] / self.l) * self.px))

    def extend(self, trace: list | np.ndarray) -> None:
        """Take in the trace points not seen yet (``trace`` is the whole episode's list so far)."""
        n = len(trace)
        if n <= self._n:
            return
        new = self.to_px(np.asarray(trace[self._n:n], dtype=float))
        stamp = lambda q: _stamp_flat(q[:, 0], q[:, 1], self.radius, self.H, self.W)  # noqa: E731
        if self._last is None:
            idx = stamp(new[:1]) if n == 1 else np.empty(0, dtype=np.int64)
            pts_from, pts_to = new[:-1], new[1:]
        else:
            idx = np.empty(0, dtype=np.int64)
            pts_from, pts_to = np.vstack((self._last[None, :], new[:-1])), new
        if len(pts_to):
            idx = np.concatenate((idx, stamp(_segment_points(pts_from, pts_to))))
        idx = np.unique(idx)
        fresh = idx[~self._mask[idx]]
        self._mask[fresh] = True
        if len(fresh):
            self._idx.append(fresh)
            self._cache = None
        self._last = new[-1]
        self._n = n

    def pixels(self) -> np.ndarray:
        """Flat indices of every trace pixel so far."""
        if self._cache is None:
            self._cache = np.concatenate(self._idx) if self._idx else np.empty(0, dtype=np.int64)
            self._idx = [self._cache]
        return self._cache


class SceneRenderer:
    """Frames of one episode: the static layer once, then the trace, rays and AGV per frame (same pixels as draw_scene).

    ``start`` and ``goal_xy`` may be None (a map alone, before the first reset); ``waypoints`` None when goal-only.
    """

    def __init__(self, grid: GridMap, start: Cell | None, goal_xy: tuple[float, float] | None,
                 waypoints: np.ndarray | None, px: int):
        cv = Canvas(grid.occupancy, grid.cell_size, px)
        l = grid.cell_size
        if start is not None:
            cv.square(grid.centre(start), 0.3 * l, START)
        if goal_xy is not None:
            cv.square(goal_xy, 0.3 * l, GOAL)
        if waypoints is not None:
            cv.polyline(waypoints, PATH, 1)
            cv.dots(waypoints, PATH, 2)
        self.canvas = cv
        self.static = cv.img
        self.waypoints = None if waypoints is None else np.asarray(waypoints, dtype=float)
        self._wp_px = None if waypoints is None else cv.to_px(waypoints)
        H, W = self.static.shape[:2]
        self._H, self._W = H, W
        self.trace = TraceLayer(grid, px, radius=0)

    # --- pixel helpers ---------------------------------------------------------------------------
    def _stamp_idx(self, cols: np.ndarray, rows: np.ndarray, radius: int) -> np.ndarray:
        """Flat pixel indices of :meth:`Canvas._stamp` (the same pixels, unordered)."""
        return _stamp_flat(cols, rows, radius, self._H, self._W)

    # --- the trace -------------------------------------------------------------------------------
    def extend_trace(self, trace: list | np.ndarray) -> None:
        """Take in the trace points not seen yet (``trace`` is the whole episode's list so far)."""
        self.trace.extend(trace)

    # --- one frame -------------------------------------------------------------------------------
    def frame(self, next_index: int, n_next: int, pose: tuple[float, float, float] | None, rays: np.ndarray | None,
              angles: np.ndarray, footprint: tuple[float, float], obstacles: np.ndarray | None = None) -> np.ndarray:
        """A new (H*px, W*px, 3) uint8 frame: the static layer, the next waypoints, the trace, the rays, the moving
        obstacles and the AGV."""
        img = self.static.copy()
        flat = img.reshape(-1, 3)
        if self._wp_px is not None:
            i0 = min(next_index, len(self._wp_px) - 1)
            p = self._wp_px[i0:i0 + n_next]
            if len(p):
                flat[self._stamp_idx(p[:, 0], p[:, 1], 3)] = NEXT
        flat[self.trace.pixels()] = TRACE
        if pose is not None:
            x, y, th = pose
            length, width = footprint
            if rays is not None and len(rays):
                ends = np.column_stack((x + rays * np.cos(th + angles), y + rays * np.sin(th + angles)))
                p0 = np.repeat(self.canvas.to_px(np.array([(x, y)])), len(ends), axis=0)
                q = _segment_points(p0, self.canvas.to_px(ends))
                flat[self._stamp_idx(q[:, 0], q[:, 1], 0)] = RAY
            self.canvas.img = img
            try:
                for poly, colour in obstacle_polygons(obstacles):
                    self.canvas.polygon(poly, colour)
                self.canvas.polygon(footprint_corners(x, y, th, length, width), AGV)
                front = footprint_corners(x + 0.4 * length * math.cos(th), y + 0.4 * length * math.sin(th), th,
                                          0.2 * length, 0.8 * width)
                self.canvas.polygon(front, AGV_FRONT)
            finally:
                self.canvas.img = self.static
        return img
