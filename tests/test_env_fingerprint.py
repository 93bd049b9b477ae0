"""The env's seeded episodes hash the same as on the code before the simulator was split into world and vehicle.

Each case builds an :class:`envs.AGVGridEnv`, runs a few seeded episodes with a driver that depends only
on what the env returns (the pure-pursuit tracker on the observations, or actions drawn from a seeded
generator), and hashes every observation (its float32 bytes), reward, ``terminated``/``truncated`` and
info (each value's ``repr``, so a float that moved in its last bit changes the hash). The pinned hashes
were computed on commit 9b3f25d, before ``envs/world.py`` and ``envs/vehicle.py`` existed: a refactor of
the simulator must leave them all unchanged. They are exact floating-point fingerprints, so they hold for
the pinned versions of numpy, numba and pymunk on x86-64 (a new pymunk may legitimately move them: rerun
``python tests/test_env_fingerprint.py`` on the old commit and the new one to tell a refactor from an
upgrade).
"""

from __future__ import annotations

import hashlib
import pickle
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from envs import AGVGridEnv
from envs.tracking import PurePursuit

ROOT = Path(__file__).resolve().parents[1]
FP = (0.9, 0.6)
#: case -> (env arguments, seeds, driver, steps per episode at most)
CASES: dict[str, tuple[dict[str, Any], tuple[int, ...], str, int]] = {
    "flat-default": ({}, (0, 1), "tracker", 400),
    "flat-random-actions": ({"map": "maps/dead-ends-10x12.map"}, (3, 4), "random", 150),
    "dict-warehouse": ({"map": "maps/warehouse-24x24.map", "obs_mode": "dict"}, (0,), "tracker", 500),
    "goal-mode": ({"obs_mode": "goal", "planner": None, "map": {"size": 10, "density": 0.15}}, (0, 1), "random", 150),
    "random-map-random-task": ({"map": {"size": 12, "density": 0.25}, "start": "random", "goal": "random",
                                "init_noise": (0.1, 0.3)}, (0, 1, 2), "tracker", 300),
    "dynamic-flat": ({"dynamic_obstacles": 5, "obs_obstacles": 3}, (0, 1), "tracker", 300),
    "dynamic-dict-crossing": ({"map": "maps/warehouse-24x24.map", "obs_mode": "dict",
                               "dynamic_obstacles": {"count": 4, "behaviour": "crossing", "yield_to_agv": True}},
                              (2,), "tracker", 300),
    "dynamic-goal": ({"obs_mode": "goal", "dynamic_obstacles": 3, "obs_obstacles": 2, "map": {"size": 12, "density": 0.1}},
                     (5,), "random", 200),
    "footprint": ({"map": "maps/warehouse-24x24.map", "footprint": FP, "planner_options": {"footprint": FP},
                   "start": (1, 1), "goal": (22, 22)}, (0,), "tracker", 600),
    "randomize-terminate": ({"randomize": {"footprint": (0.8, 1.2), "mass": (15, 25), "traction": (0.7, 1.3),
                                           "start_noise": (0.2, 0.4)}, "terminate_on_collision": True,
                             "reward_weights": {"time": -0.3}}, (0, 1, 2), "random", 200),
    "scenarios-sampled": ({"map": "maps/corridor-5x30.map", "scenarios": [((1, 0), (3, 29)), ((2, 3), (1, 20))],
                           "scenario_order": "sample", "frame_skip": 3}, (7, 8), "tracker", 300),
    "aco-planner-short-limit": ({"planner": "aco-improved", "time_limit": 6.0}, (0,), "tracker", 400),
}

#: sha256 (first 24 hex digits) of each case, computed on commit 9b3f25d (before the world/vehicle split)
PINNED = {
    "aco-planner-short-limit": "011d5e1f2790712a82fd684f",
    "dict-warehouse": "0587a8627260eefe915494f4",
    "dynamic-dict-crossing": "e050097b1eeddaa92dfcc961",
    "dynamic-flat": "f12c5f92b023b1fb151c2f77",
    "dynamic-goal": "25d7c1d1d7787b0c54cdddb1",
    "flat-default": "d2ff60bc0f4966702aec2911",
    "flat-random-actions": "37b391cacf6085b6808ea174",
    "footprint": "fdf84859864d5944a02979c5",
    "goal-mode": "62b18f797435fc4d1c7c1186",
    "random-map-random-task": "81bee51f031061928246c79c",
    "randomize-terminate": "9ae772b13efe6a380fb39f44",
    "scenarios-sampled": "d47897b6fdff85f2a661450a",
}


class _Hasher:
    def __init__(self) -> None:
        self.h = hashlib.sha256()

    def obs(self, obs: Any) -> None:
        if isinstance(obs, dict):
            for key in sorted(obs):
                self.h.update(key.encode())
                self.obs(obs[key])
        else:
            a = np.asarray(obs)
            self.h.update(f"{a.dtype}{a.shape}".encode())
            self.h.update(a.tobytes())

    def info(self, info: dict[str, Any]) -> None:
        for key in sorted(info):
            self.h.update(f"{key}={info[key]!r};".encode())

    def text(self, text: str) -> None:
        self.h.update(text.encode())


def episode_hash(name: str) -> str:
    """The hash of case ``name``'s episodes (after the first episode of the first seed the env is pickled and the
    clone continues, so the world's pickling is part of the fingerprint)."""
    kwargs, seeds, driver, max_steps = CASES[name]
    kwargs = {k: (str(ROOT / v) if k == "map" and isinstance(v, str) else v) for k, v in kwargs.items()}
    env = AGVGridEnv(**kwargs)
    hasher = _Hasher()
    for i, seed in enumerate(seeds):
        obs, info = env.reset(seed=seed)
        hasher.obs(obs)
        hasher.info(info)
        tracker = PurePursuit.from_env(env) if driver == "tracker" else None
        if tracker is not None:
            tracker.reset()
        rng = np.random.default_rng(seed)
        for k in range(max_steps):
            if k == 40 and i == 0:
                env = pickle.loads(pickle.dumps(env))
            if tracker is not None:
                action = tracker(obs) if env.obs_mode != "goal" else tracker.act_env(env)
            else:
                action = rng.uniform(-0.3, 1.0, 2) if k % 20 < 15 else rng.uniform(-1.0, 1.0, 2)
            obs, reward, terminated, truncated, info = env.step(action)
            hasher.obs(obs)
            hasher.info(info)
            hasher.text(f"{reward!r}{terminated}{truncated}")
            if env.obs_mode == "goal":
                hasher.text(repr(env.compute_reward(obs["achieved_goal"], obs["desired_goal"], info)))
            if terminated or truncated:
                break
        hasher.text(f"|{k}|")
    return hasher.h.hexdigest()[:24]


@pytest.mark.parametrize("name", sorted(CASES))
def test_seeded_episodes_hash_as_before_the_refactor(name: str) -> None:
    assert episode_hash(name) == PINNED[name], f"case {name!r}: an observation, reward, flag or info changed"


def test_the_cases_cover_every_observation_mode_and_moving_obstacles() -> None:
    modes = {CASES[n][0].get("obs_mode", "flat") for n in CASES}
    assert modes == {"flat", "dict", "goal"}
    assert {bool(CASES[n][0].get("dynamic_obstacles")) for n in CASES} == {True, False}
    assert set(PINNED) == set(CASES)


if __name__ == "__main__":  # print the hashes of this checkout (to pin them, or to compare two commits)
    for case in sorted(CASES) if len(sys.argv) < 2 else sys.argv[1:]:
        print(f'    "{case}": "{episode_hash(case)}",')
