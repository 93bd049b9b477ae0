"""Gymnasium environments over a pymunk world: an AGV that drives the planner's paths.

Importing the package registers the ids in :data:`ENV_IDS` (safe to run twice):

* ``AGVGrid-v0``: the project's default 20x20 map, corner to corner, waypoints planned by A*.
* ``AGVGridRandom-v0``: a new random 20x20 map (density 0.2) from ``self.np_random`` at every reset.
* ``AGVGridGoal-v0``: the default map with no waypoints (goal-only driving, reward towards the goal).
"""

from __future__ import annotations

import gymnasium as gym

from envs.config import DEFAULT_REWARD_WEIGHTS, EnvConfig, default_config
from envs.env import AGVGridEnv

ENTRY_POINT = "envs.env:AGVGridEnv"

#: registered id -> keyword arguments it binds
ENV_IDS: dict[str, dict] = {
    "AGVGrid-v0": {},
    "AGVGridRandom-v0": {"map": {"size": 20, "density": 0.2}},
    "AGVGridGoal-v0": {"planner": None},
}


def register_envs() -> None:
    """Register every id of :data:`ENV_IDS` that is not registered yet."""
    for env_id, kwargs in ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=ENTRY_POINT, kwargs=dict(kwargs))


register_envs()

__all__ = ["AGVGridEnv", "DEFAULT_REWARD_WEIGHTS", "ENV_IDS", "EnvConfig", "default_config", "register_envs"]
