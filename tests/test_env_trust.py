"""The simulator refuses what it cannot honour: typed arguments, checked waypoints, a footprint that fits at the start."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from helpers import grid_from

import envs  # noqa: F401  (registers the ids)
from agv_aco import default_map
from envs import AGVGridEnv, EnvConfig


@pytest.mark.parametrize("kwargs, match", [
    ({"terminate_on_collision": "no"}, "terminate_on_collision must be True or False"),
    ({"terminate_on_collision": 1}, "terminate_on_collision"),
    ({"planner_options": {"corner_cutting": "no"}}, "corner_cutting must be True or False"),
    ({"planner_options": {"corner_cuting": True}}, "has no option 'corner_cuting'"),
    ({"planner": "astra"}, "planner must be None or one of"),
    ({"planner": None, "planner_options": {"corner_cutting": True}}, "planner_options need a planner"),
    ({"init_noise": (5, 0)}, "init_noise\\[0\\]"),
    ({"init_noise": (0.6, 0)}, "init_noise position must be < 0.45 of a cell"),
    ({"start": (0.5, 0)}, "start must be a \\(row, col\\) pair of integers"),
    ({"start": (True, 0)}, "start must be a \\(row, col\\) pair of integers"),
    ({"goal": "19,19"}, "goal must be a \\(row, col\\) pair of integers"),
    ({"footprint": (1.2, 0.1), "max_yaw_rate": 3.0}, "tunnel"),
    ({"bogus": 1}, "has no argument 'bogus'"),
    ({"map": {"size": 20, "densty": 0.2}}, "unknown key"),
    ({"reward_weights": {"progres": 1.0}}, "unknown key"),
    ({"render_mode": "video"}, "render_mode"),
])
def test_bad_arguments_are_refused_naming_them(kwargs, match):
    with pytest.raises(ValueError, match=match):
        AGVGridEnv(**kwargs)


def test_text_arguments_are_typed_by_their_rules():
    assert EnvConfig.parse({"terminate_on_collision": "no", "max_speed": "2", "footprint": "0.5,0.3"}) == {
        "terminate_on_collision": False, "max_speed": 2.0, "footprint": (0.5, 0.3)}
    for texts, match in (({"max_speed": "abc"}, "max_speed"), ({"footprint": "1"}, "footprint"),
                         ({"bogus": "1"}, "has no option 'bogus'"), ({"time_limit": "-5"}, "time_limit"),
                         ({"terminate_on_collision": "flase"}, "true/yes/1/false/no/0")):
        with pytest.raises(ValueError, match=match):
            EnvConfig.parse(texts)


def test_waypoints_must_be_a_path_of_neighbouring_free_cells_unless_raw():
    grid = grid_from(["....", "....", "...."])
    env = AGVGridEnv(map=grid, planner=None)
    with pytest.raises(ValueError, match="not a move to a neighbour"):
        env.reset(options={"waypoints": [(0, 0), (0, 2), (2, 3)]})
    with pytest.raises(ValueError, match=r"options\['waypoints'\]\[1\] must be a \(row, col\) pair"):
        env.reset(options={"waypoints": [(0, 0), (0.5, 1), (2, 3)]})
    raw = AGVGridEnv(map=grid, planner=None, raw_waypoints=True)
    _, info = raw.reset(options={"waypoints": [(0, 0), (0, 2), (2, 3)]})
    assert info["n_waypoints"] == 3
    with pytest.raises(ValueError, match="reset options take keys"):
        env.reset(options={"waypoint": [(0, 0)]})


def test_a_footprint_that_does_not_fit_at_the_start_is_an_error():
    env = AGVGridEnv(footprint=(1.35, 0.9))
    with pytest.raises(ValueError, match=r"does not fit at the start cell \(0, 0\)"):
        env.reset(seed=0)
    _, info = AGVGridEnv(footprint=(0.6, 0.4)).reset(seed=0)  # the default fits, clear of everything
    assert info["clearance"] > 0


def test_anti_tunnelling_bound_covers_the_spinning_corner():
    # a long thin AGV: the old speed-only bound (1.0 * 0.02 <= 0.25 * 0.1) passed; a corner moves 0.038 m per substep
    with pytest.raises(ValueError, match="tunnel"):
        AGVGridEnv(footprint=(0.6, 0.1))
    env = AGVGridEnv(footprint=(0.6, 0.1), physics_dt=0.005, frame_skip=20)
    assert env.step_dt == pytest.approx(0.1)


def test_the_registered_envs_still_make_and_step():
    env = gym.make("AGVGrid-v0")
    obs, info = env.reset(seed=0)
    obs, *_ = env.step(np.zeros(2, np.float32))
    assert env.observation_space.contains(obs) and env.unwrapped.grid.shape == default_map().shape
