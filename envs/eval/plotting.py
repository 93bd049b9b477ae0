"""Matplotlib drawing of one driven run: map, planned path, driven trajectory, collisions."""

from __future__ import annotations

import numpy as np

from agv_aco.core.grid import Cell, GridMap
from agv_aco.plotting import draw_map
from envs.eval.rollout import RolloutRecord


def draw_rollout(ax, grid: GridMap, rec: RolloutRecord, start: Cell, goal: Cell,
                 path_label: str = "planned path") -> None:
    """Draw a ``rollout(..., keep_trajectory=True)`` record on ``ax`` (the caller sets the title)."""
    draw_map(ax, grid)
    if rec.path:
        xy = grid.centres(rec.path)
        ax.plot(xy[:, 0], xy[:, 1], "--", color="tab:blue", linewidth=1.2, label=path_label)
    if rec.trajectory is not None:
        t = rec.trajectory
        ax.plot(t[:, 0], t[:, 1], "-", color="tab:orange", linewidth=2.0, label="driven")
    if rec.collision_log:
        c = np.array([(x, y) for _, x, y in rec.collision_log])
        ax.plot(c[:, 0], c[:, 1], "x", color="tab:red", markersize=9, markeredgewidth=2, label="collision")
    for cell, marker, colour in ((start, "o", "tab:green"), (goal, "*", "tab:red")):
        x, y = grid.centre(cell)
        ax.plot([x], [y], marker, color=colour, markersize=11)
