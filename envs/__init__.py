"""Gymnasium environments over a pymunk world: an AGV that drives the planner's paths.

Importing the package registers the ids in :data:`ENV_IDS` (safe to run twice):

* ``AGVGrid-v0``: the project's default 20x20 map, corner to corner, waypoints planned by A*.
* ``AGVGridRandom-v0``: a new random 20x20 map (density 0.2) from ``self.np_random`` at every reset.
* ``AGVGridGoal-v0``: the default map with no waypoints (goal-only driving, reward towards the goal).

Each id's ``max_episode_steps`` is the env's own step count of its ``time_limit`` (1000 steps of
0.1 s for 100 s), so ``env.spec.max_episode_steps`` is set and the outer ``TimeLimit`` that
``gym.make`` adds ends an episode on the same step as the env (``truncated`` either way). Passing a
longer ``time_limit`` (or a shorter step) to ``gym.make`` needs ``max_episode_steps`` to match; the
env warns at its first reset when the registered limit is the shorter.
"""

from __future__ import annotations

import gymnasium as gym

from envs.config import DEFAULT_REWARD_WEIGHTS, EnvConfig, default_config
from envs.env import AGVGridEnv, episode_steps

ENTRY_POINT = "envs.env:AGVGridEnv"

#: registered id -> keyword arguments it binds
ENV_IDS: dict[str, dict] = {
    "AGVGrid-v0": {},
    "AGVGridRandom-v0": {"map": {"size": 20, "density": 0.2}},
    "AGVGridGoal-v0": {"planner": None},
}


def max_episode_steps(kwargs: dict) -> int:
    """The env's own episode length in steps for these constructor arguments (defaults for the missing ones)."""
    d = default_config()
    return episode_steps(kwargs.get("time_limit", d["time_limit"]),
                         kwargs.get("physics_dt", d["physics_dt"]) * kwargs.get("frame_skip", d["frame_skip"]))


def register_envs() -> None:
    """Register every id of :data:`ENV_IDS` that is not registered yet, with ``max_episode_steps`` from its time limit."""
    for env_id, kwargs in ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=ENTRY_POINT, kwargs=dict(kwargs),
                         max_episode_steps=max_episode_steps(kwargs))


register_envs()

__all__ = ["AGVGridEnv", "DEFAULT_REWARD_WEIGHTS", "ENV_IDS", "EnvConfig", "default_config", "max_episode_steps",
           "register_envs"]
