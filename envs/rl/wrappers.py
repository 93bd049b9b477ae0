"""Training-env wrappers: a new seeded random map (and task) at every reset, and observations scaled to [-1, 1]."""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np

from agv_aco.core.connectivity import connected_region
from agv_aco.core.grid import GridMap
from agv_aco.maps.generate import random_map
from envs.env import AGVGridEnv
from envs.rl.config import TRAIN_SEED_BASE, VAL_SEED_BASE, TrainConfig


class RandomMaps(gym.Wrapper):
    """A new seeded random map at every reset (seed drawn from ``[seed_low, seed_high)`` by the wrapper's rng).

    The task is corner to corner, or, with probability ``random_tasks``, a random start/goal pair at
    least ``min_task_cells`` apart in the start corner's connected region (shorter tasks: more
    successes early in training).
    """

    def __init__(self, env: gym.Env, sizes: tuple[int, int], density: float, seed_low: int = TRAIN_SEED_BASE,
                 seed_high: int = VAL_SEED_BASE, random_tasks: float = 0.0, min_task_cells: float = 3.0):
        super().__init__(env)
        self.sizes, self.density = (int(sizes[0]), int(sizes[1])), float(density)
        self.seed_low, self.seed_high = int(seed_low), int(seed_high)
        self.random_tasks, self.min_task_cells = float(random_tasks), float(min_task_cells)
        self._rng = np.random.default_rng()
        self.map_seed: int | None = None

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[Any, dict]:
        """Draw the next map and task (reseeding the stream when ``seed`` is given) and reset the env on it."""
        if seed is not None:
            self._rng = np.random.default_rng([int(seed), 0x5EED])
        size = int(self._rng.integers(self.sizes[0], self.sizes[1] + 1))
        self.map_seed = int(self._rng.integers(self.seed_low, self.seed_high))
        grid = random_map(size, size, self.density, seed=self.map_seed)
        opts: dict[str, Any] = {"map": grid}
        if self.random_tasks > 0 and self._rng.random() < self.random_tasks:
            opts["start"], opts["goal"] = self._task(grid)
        opts.update(options or {})
        return self.env.reset(seed=seed, options=opts)

    def _task(self, grid: GridMap) -> tuple[tuple[int, int], tuple[int, int]]:
        cells = np.argwhere(connected_region(grid, (0, 0)))
        for _ in range(100):
            a, b = self._rng.integers(len(cells), size=2)
            if math.dist(cells[a], cells[b]) >= self.min_task_cells:
                break
        return (int(cells[a][0]), int(cells[a][1])), (int(cells[b][0]), int(cells[b][1]))


class ScaleObs(gym.ObservationWrapper):
    """Divide the flat observation by its bound per entry, so every entry lies in [-1, 1]."""

    def __init__(self, env: gym.Env):
        super().__init__(env)
        self.scale = obs_scale(env)
        box = env.observation_space
        self.observation_space = gym.spaces.Box((box.low / self.scale).astype(np.float32),
                                                (box.high / self.scale).astype(np.float32), dtype=np.float32)

    def observation(self, observation: np.ndarray) -> np.ndarray:
        """Scaled observation."""
        return (np.asarray(observation, dtype=np.float32) / self.scale).astype(np.float32)


def obs_scale(env: gym.Env) -> np.ndarray:
    """Per-entry bound ``max(|low|, |high|)`` of an env's flat observation space."""
    box = env.observation_space
    if not isinstance(box, gym.spaces.Box):
        raise ValueError("the PPO baselines need obs_mode='flat'")
    return np.maximum(np.maximum(np.abs(box.low), np.abs(box.high)), 1e-6).astype(np.float32)


def make_train_env(cfg: TrainConfig) -> gym.Env:
    """One training env: AGVGridEnv on random training maps, observations scaled."""
    env = AGVGridEnv(**cfg.env_kwargs(training=True))
    return ScaleObs(RandomMaps(env, cfg.map_sizes, cfg.density, random_tasks=cfg.random_tasks))
