"""The observation from sensor parts: the parts tile the vector, give the spaces, and a new sensor is one part."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium import spaces

from envs import AGVGridEnv
from envs.config import EnvConfig
from envs.observation import PARTS, ObservationLayout, SensorPart, Snapshot, layout_keys
from envs.rl.config import OBS_LAYOUT_KEYS

CONFIGS = [EnvConfig(), EnvConfig(n_rays=7, n_waypoints=2), EnvConfig(obs_obstacles=3, dynamic_obstacles=2),
           EnvConfig(n_waypoints=1, n_rays=1, obs_obstacles=1)]


@pytest.mark.parametrize("cfg", CONFIGS, ids=["default", "7-rays", "obstacles", "smallest"])
def test_the_parts_tile_the_vector_in_order(cfg: EnvConfig) -> None:
    layout = ObservationLayout(cfg)
    names = [p.name for p in PARTS if p.present(cfg)]
    assert list(layout.slices) == names
    stop = 0
    for name, sl in layout.slices.items():  # contiguous, no gap, no overlap, each as long as its bounds
        assert sl.start == stop and sl.stop > sl.start and sl.step is None
        lo, hi = layout.part_bounds[name]
        assert len(lo) == len(hi) == sl.stop - sl.start and np.all(lo <= hi)
        stop = sl.stop
    assert stop == layout.size == len(layout.low) == len(layout.high)
    assert layout.size == 2 + 2 * cfg.n_waypoints + 4 + cfg.n_rays + 4 * cfg.obs_obstacles
    kept = [i for p in layout.parts if p.goal_mode for i in range(layout.slices[p.name].start, layout.slices[p.name].stop)]
    assert layout.goal_index.tolist() == kept and "goal" not in [p.name for p in layout.parts if p.goal_mode]


@pytest.mark.parametrize("mode", ["flat", "dict", "goal"])
def test_every_mode_takes_its_space_from_the_parts(mode: str) -> None:
    env = AGVGridEnv(obs_mode=mode, obs_obstacles=2, dynamic_obstacles=2, planner=None if mode == "goal" else "astar")
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    layout = env.layout
    if mode == "dict":
        assert list(env.observation_space.spaces) == sorted(layout.slices) or list(obs) == list(layout.slices)
        flat = np.concatenate([obs[k] for k in layout.slices])
        assert np.array_equal(flat, env._last_obs)
    elif mode == "goal":
        assert np.array_equal(obs["observation"], env._last_obs[layout.goal_index])
        assert env.observation_space["observation"].shape == (len(layout.goal_index),)
    else:
        assert isinstance(env.observation_space, spaces.Box) and env.observation_space.shape == (layout.size,)


def test_layout_keys_are_exactly_the_fields_that_change_the_layout() -> None:
    base = ObservationLayout(EnvConfig(obs_obstacles=1, dynamic_obstacles=1))
    changes = {"n_rays": 9, "ray_range": 3.0, "n_waypoints": 2, "obs_distance_clip": 4.0, "max_speed": 0.5,
               "max_yaw_rate": 1.0, "obs_obstacles": 2, "mass": 30.0, "time_limit": 5.0, "goal_tolerance": 0.5,
               "frame_skip": 2, "render_cell_px": 8}
    for name, value in changes.items():
        other = ObservationLayout(EnvConfig(**{"obs_obstacles": 1, "dynamic_obstacles": 1, name: value}))
        same = other.size == base.size and np.array_equal(other.low, base.low) and np.array_equal(other.high, base.high)
        assert same == (name not in layout_keys()), name
    assert set(OBS_LAYOUT_KEYS) == set(layout_keys()) == set(changes) - {"mass", "time_limit", "goal_tolerance",
                                                                          "frame_skip", "render_cell_px"}


def _clock_bounds(cfg: EnvConfig):
    return np.zeros(1), np.array([cfg.time_limit])


def _fill_clock(out: np.ndarray, s: Snapshot) -> None:
    out[0] = s.speed * 0.0 + 7.0


def test_a_new_sensor_is_one_part() -> None:
    clock = SensorPart("clock", _clock_bounds, _fill_clock, True, ("time_limit",))
    cfg = EnvConfig(time_limit=5.0)
    layout = ObservationLayout(cfg, (*PARTS, clock))
    env = AGVGridEnv(time_limit=5.0)
    env.reset(seed=0)
    u = env.unwrapped
    snap = Snapshot(u.grid.occupancy, u.grid.cell_size, u.pose, u.vehicle.velocity, u.vehicle.angles, u.ray_range,
                    np.array([u.goal_xy]), u.path_xy, 1, u.obstacles, None, cfg)
    obs = layout.flat(snap)
    assert layout.slices["clock"] == slice(layout.size - 1, layout.size) and obs[-1] == 5.0  # clipped to its bound
    assert np.array_equal(obs[:-1], ObservationLayout(cfg).flat(snap))  # the other parts are untouched
    assert layout.goal_index[-1] == layout.size - 1 and "time_limit" in layout_keys((*PARTS, clock))
