"""The arc tracker (envs.tracking_arcs): follows kinematic plans, reverses where they do, a car never turns in place."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_kinematic import WALLS, footprint_problems

from agv_aco.core.grid import GridMap
from agv_aco.planners import plan
from envs.tracking_arcs import ArcTracker, simulate


def _deviation(driven: np.ndarray, planned: np.ndarray) -> float:
    d = np.hypot(driven[:, None, 0] - planned[None, :, 0], driven[:, None, 1] - planned[None, :, 1])
    return float(d.min(axis=1).max())


def _dead_end() -> GridMap:
    occ = np.ones((12, 40), dtype=bool)
    occ[4:8, 1:20] = False
    occ[1:11, 1:10] = False
    return GridMap(occ, 0.25)


def test_car_like_follows_a_reversing_plan_without_turning_in_place():
    g = _dead_end()
    res = plan(g, (5, 17), (5, 4), planner="hybrid-astar", footprint=(0.9, 0.6), min_radius=1.0, start_heading=0,
               goal_heading=0, reverse=True)
    assert res.success
    tr = ArcTracker(res.motion, res.directions, kinematics="car-like", min_radius=1.0)
    driven, cmds = simulate(tr)
    assert tr.done
    assert np.hypot(*(driven[-1, :2] - res.motion[-1, :2])) < 0.05
    assert (cmds[:, 0] < 0).any()  # it backs up where the plan does
    assert (np.abs(cmds[:, 1]) <= np.abs(cmds[:, 0]) / 1.0 + 1e-9).all()  # never a tighter turn than the radius
    assert (np.abs(cmds[:, 0]) > 0).all()  # never on the spot
    assert _deviation(driven, res.motion) < 0.05
    assert footprint_problems(g, driven, 0.9, 0.6, 0.0) == []


def test_diff_drive_follows_arcs_and_rotations():
    res = plan(WALLS, (16, 3), (3, 26), planner="lattice", footprint=(0.9, 0.6), min_radius=0.5, smooth=False,
               start_heading=-90)
    assert res.success and (res.directions == 0).any()
    tr = ArcTracker(res.motion, res.directions, kinematics="diff-drive")
    driven, cmds = simulate(tr)
    assert tr.done and np.hypot(*(driven[-1, :2] - res.motion[-1, :2])) < 0.05
    assert ((cmds[:, 0] == 0) & (cmds[:, 1] != 0)).any()  # it turns in place where the plan does
    assert _deviation(driven, res.motion) < 0.05
    assert footprint_problems(WALLS, driven, 0.9, 0.6, 0.0) == []


def test_car_like_refuses_rotations_and_bad_arguments():
    poses = np.array([[0, 0, 0], [0, 0, 0.5], [1, 0, 0.5]], dtype=float)
    with pytest.raises(ValueError, match="pose 1"):
        ArcTracker(poses, np.array([1, 0, 1]), kinematics="car-like")
    with pytest.raises(ValueError, match="kinematics"):
        ArcTracker(poses, np.array([1, 0, 1]), kinematics="tank")
    with pytest.raises(ValueError, match="min_radius"):
        ArcTracker(poses, np.array([1, 1, 1]), min_radius=-1.0)
    assert math.isfinite(ArcTracker(poses, np.array([1, 0, 1])).command(0, 0, 0)[1])
