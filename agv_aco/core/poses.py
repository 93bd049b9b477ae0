"""Poses in metres: a plan's (x, y, yaw) in the map frame, cells from metres, and a nav_msgs/Path-shaped export.

Frames. The *grid frame* is the paper's (:mod:`agv_aco.core.grid`): origin at the lower-left corner of the
map, x along the columns, y up, so cell ``(r, c)`` has its centre at ``((c + 0.5) l, (H - r - 0.5) l)``. The
*map frame* is a ROS map's: the grid frame rotated by the grid's ``origin`` yaw and moved to its ``(x, y)``
(nav2's OccupancyGrid puts its cell (i, j) at ``origin + R(yaw) ((i + 0.5) l, (j + 0.5) l)`` with j counted
from the bottom, which is the same point). A pose is the footprint's centre and heading.
"""

from __future__ import annotations

import json
import math
import os
from typing import Any

import numpy as np

from agv_aco.core.grid import DIRECTION_OFFSETS, Cell, GridMap
from agv_aco.plain import write_text_atomic
from agv_aco.validate import output_file

#: yaw (grid frame) of the moves in direction index k: row up is +y
DIRECTION_YAWS: np.ndarray = np.arctan2(-DIRECTION_OFFSETS[:, 0], DIRECTION_OFFSETS[:, 1]).astype(float)
PATH_SUFFIXES = (".json", ".yaml", ".yml")


def to_world(grid: GridMap, poses: np.ndarray) -> np.ndarray:
    """(N, 3) grid-frame poses -> map-frame poses (the grid's origin applied; yaw wrapped to (-pi, pi])."""
    p = np.asarray(poses, dtype=float).reshape(-1, 3)
    ox, oy, oyaw = grid.origin
    c, s = math.cos(oyaw), math.sin(oyaw)
    out = np.empty_like(p)
    out[:, 0] = ox + c * p[:, 0] - s * p[:, 1]
    out[:, 1] = oy + s * p[:, 0] + c * p[:, 1]
    out[:, 2] = wrap(p[:, 2] + oyaw)
    return out


def to_grid_frame(grid: GridMap, x: float, y: float) -> tuple[float, float]:
    """A map-frame point in the grid frame."""
    ox, oy, oyaw = grid.origin
    dx, dy = x - ox, y - oy
    c, s = math.cos(oyaw), math.sin(oyaw)
    return c * dx + s * dy, -s * dx + c * dy


def wrap(a: Any) -> Any:
    """Angles wrapped to (-pi, pi]."""
    return np.pi - np.mod(np.pi - np.asarray(a, dtype=float), 2 * np.pi)


def cell_to_world(grid: GridMap, cell: Cell) -> tuple[float, float]:
    """The map-frame centre of a cell."""
    x, y = grid.centre(cell)
    p = to_world(grid, np.array([[x, y, 0.0]]))[0]
    return float(p[0]), float(p[1])


def world_to_cell(grid: GridMap, x: float, y: float, what: str = "point") -> Cell:
    """The cell holding map-frame point (x, y); a point off the map raises ValueError naming it and the map's extent."""
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in (x, y)):
        raise ValueError(f"{what} must be two finite numbers X,Y in metres, got {x!r}, {y!r}")
    gx, gy = to_grid_frame(grid, float(x), float(y))
    w, h = grid.width * grid.cell_size, grid.height * grid.cell_size
    if not (0.0 <= gx < w and 0.0 <= gy < h):
        corners = to_world(grid, np.array([[0, 0, 0], [w, h, 0]], dtype=float))
        raise ValueError(f"{what} ({x:g}, {y:g}) m is outside the map {grid.name or ''}: it spans "
                         f"({corners[0, 0]:g}, {corners[0, 1]:g}) to ({corners[1, 0]:g}, {corners[1, 1]:g}) m "
                         f"(origin {grid.origin[0]:g}, {grid.origin[1]:g}, yaw {grid.origin[2]:g})")
    return grid.cell_at(gx, gy)


def cell_path_poses(grid: GridMap, path: list[Cell], headings: list[int] | None = None) -> np.ndarray:
    """Grid-frame (N, 3) poses of a cell path: cell centres, yaw of the direction index in ``headings`` when
    given (footprint plans), else along the next step (the last pose keeps the last step's yaw)."""
    if len(path) == 0:
        return np.zeros((0, 3))
    xy = grid.centres(path)
    if headings is not None:
        yaw = DIRECTION_YAWS[np.asarray(headings, dtype=np.int64)]
    elif len(path) > 1:
        d = np.diff(xy, axis=0)
        yaw = np.arctan2(d[:, 1], d[:, 0])
        yaw = np.append(yaw, yaw[-1])
    else:
        yaw = np.zeros(1)
    return np.column_stack((xy, yaw))


def plan_poses(grid: GridMap, result: Any) -> np.ndarray:
    """Map-frame (N, 3) poses ``(x, y, yaw)`` of a PlanResult: its continuous motion when a kinematic planner
    made one, else its cells' centres and headings."""
    motion = getattr(result, "motion", None)
    local = np.asarray(motion, dtype=float) if motion is not None else cell_path_poses(grid, result.path, result.headings)
    return to_world(grid, local)


def nav_path(poses: np.ndarray, frame_id: str = "map") -> dict[str, Any]:
    """A dict shaped like a ROS nav_msgs/Path: header.frame_id and poses of geometry_msgs/PoseStamped."""
    header = {"frame_id": frame_id, "stamp": {"sec": 0, "nanosec": 0}}
    out = []
    for x, y, yaw in np.asarray(poses, dtype=float).reshape(-1, 3):
        out.append({"header": header, "pose": {
            "position": {"x": float(x), "y": float(y), "z": 0.0},
            "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2.0), "w": math.cos(yaw / 2.0)}}})
    return {"header": header, "poses": out}


def check_path_file(path: str | os.PathLike) -> None:
    """Refuse a --path-out file before any work: it must end in .json, .yaml or .yml and be writable."""
    output_file(path, "--path-out", suffix=PATH_SUFFIXES)


def write_nav_path(path: str | os.PathLike, poses: np.ndarray, frame_id: str = "map") -> None:
    """Write :func:`nav_path` as JSON or YAML (by the suffix), atomically."""
    check_path_file(path)
    msg = nav_path(poses, frame_id)
    if str(path).lower().endswith(".json"):
        text = json.dumps(msg, indent=1) + "\n"
    else:
        import yaml

        class _NoAliases(yaml.SafeDumper):
            def ignore_aliases(self, data: Any) -> bool:
                return True

        text = yaml.dump(msg, Dumper=_NoAliases, sort_keys=False)
    write_text_atomic(path, text)
