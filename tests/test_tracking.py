"""The pure-pursuit tracker drives planned paths to the goal without touching obstacles."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401  (registers the ids)
from agv_aco import GridMap, default_map, default_task, plan
from envs import AGVGridEnv, tracking
from envs.tracking import PurePursuit


def drive(env: gym.Env, tracker: PurePursuit, from_state: bool = False, **reset: object) -> dict:
    return tracking.drive(env, tracker, from_state=from_state, **reset)


@pytest.mark.parametrize("from_state", [False, True])
def test_follows_the_astar_path_on_the_default_map(from_state: bool) -> None:
    env = gym.make("AGVGrid-v0")
    info = drive(env, PurePursuit.from_env(env), from_state, seed=0)
    assert info["is_success"] and info["collisions"] == 0 and info["contact_time_s"] == 0.0
    assert info["min_clearance"] > 0.05 and info["max_path_deviation"] < 0.3
    assert info["waypoint_index"] >= info["n_waypoints"] - 1
    assert info["distance_travelled"] == pytest.approx(info["path_length"], rel=0.1)


def test_follows_given_waypoints_of_each_core_planner() -> None:
    g = default_map()
    env = gym.make("AGVGrid-v0", obs_mode="dict")
    tracker = PurePursuit.from_env(env)
    for planner in ("astar", "dijkstra"):
        path = plan(g, *default_task(g), planner=planner).path
        info = drive(env, tracker, seed=0, options={"waypoints": path})
        assert info["is_success"] and info["collisions"] == 0, planner


def test_reaches_the_goal_on_open_maps_goal_only() -> None:
    env = AGVGridEnv(map=GridMap(np.zeros((10, 10), bool)), planner=None)
    tracker = PurePursuit.from_env(env)
    for goal in ((9, 9), (0, 9), (5, 2), (9, 0)):
        info = drive(env, tracker, seed=0, options={"start": (0, 0), "goal": goal})
        assert info["is_success"] and info["collisions"] == 0, goal


def test_reaches_the_goal_on_open_maps_from_any_heading() -> None:
    env = AGVGridEnv(map=GridMap(np.zeros((8, 8), bool)), start=(4, 4), goal=(0, 0), init_noise=(0.2, np.pi))
    tracker = PurePursuit.from_env(env)
    for seed in range(4):
        info = drive(env, tracker, seed=seed)
        assert info["is_success"] and info["collisions"] == 0


def test_drives_a_diagonal_between_obstacle_corners() -> None:
    # free band |row - col| <= 1: the path runs diagonally, obstacle corners 0.71 m either side of it
    n = 10
    r, c = np.indices((n, n))
    occ = np.abs(r - c) > 1
    env = AGVGridEnv(map=GridMap(occ), start=(0, 0), goal=(n - 1, n - 1))
    info = drive(env, PurePursuit.from_env(env), seed=0)
    assert info["is_success"] and info["collisions"] == 0 and info["min_clearance"] > 0.1


def _corridor(moves: list[tuple[int, int, int]], shape: tuple[int, int], start: tuple[int, int]) -> tuple[GridMap, list]:
    """A one-cell corridor along ``moves`` (d_row, d_col, repeats); diagonal steps free just their two side cells."""
    free = np.zeros(shape, bool)
    cells = [start]
    free[start] = True
    for dr, dc, k in moves:
        for _ in range(k):
            r, c = cells[-1]
            if dr and dc:
                free[r + dr, c] = free[r, c + dc] = True
            cells.append((r + dr, c + dc))
            free[cells[-1]] = True
    return GridMap(~free), cells


def test_drives_zigzag_corridors_with_sharp_turns() -> None:
    # 90-degree bends, 45-degree turns onto diagonals, a 90-degree turn between two diagonals
    moves = [(0, 1, 4), (1, 0, 3), (1, 1, 2), (0, 1, 3), (1, 0, 2), (1, -1, 2), (0, -1, 4), (-1, -1, 2), (-1, 0, 2)]
    grid, cells = _corridor(moves, (14, 14), (1, 1))
    env = AGVGridEnv(map=grid, waypoints=cells)
    info = drive(env, PurePursuit.from_env(env), seed=0)
    assert info["is_success"] and info["collisions"] == 0 and info["turns"] >= 8
    env = AGVGridEnv(map=grid, start=cells[0], goal=cells[-1])  # and A*'s own path through it
    info = drive(env, PurePursuit.from_env(env), seed=0)
    assert info["is_success"] and info["collisions"] == 0


def test_random_maps_are_driven_without_collisions() -> None:
    env = gym.make("AGVGrid-v0", map={"size": 20, "density": 0.3})
    tracker = PurePursuit.from_env(env)
    for seed in range(8):
        info = drive(env, tracker, seed=seed)
        assert info["is_success"] and info["collisions"] == 0, seed


def test_flat_observations_need_the_layout() -> None:
    env = gym.make("AGVGrid-v0")
    obs, _ = env.reset(seed=0)
    with pytest.raises(ValueError, match="from_env"):
        PurePursuit()(obs)
    a = PurePursuit.from_env(env)(obs)
    assert a.shape == (2,) and a.dtype == np.float32 and np.all(np.abs(a) <= 1)


def test_drive_helper_and_collision_log_on_a_corner_cutting_path() -> None:
    g = default_map()
    path = plan(g, *default_task(g), corner_cutting=True).path
    env = gym.make("AGVGrid-v0", terminate_on_collision=True)
    info = tracking.drive(env, seed=0, options={"waypoints": path})
    log = env.unwrapped.collision_log
    assert info["collisions"] == len(log) >= 1 and not info["is_success"]
    t, x, y = log[0]
    assert 0 < t <= info["time_s"] and g.is_free(g.cell_at(x, y))
