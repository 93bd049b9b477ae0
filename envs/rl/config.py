"""TrainConfig: everything that defines one PPO training run (saved beside the model as JSON), and the map seed ranges."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from agv_aco.validate import Int, Pair, check_choice, check_int, check_real

#: map seed ranges: training maps come from [TRAIN_SEED_BASE, VAL_SEED_BASE), validation and test maps above
TRAIN_SEED_BASE = 0
VAL_SEED_BASE = 1_000_000
TEST_SEED_BASE = 2_000_000
OBS_SETTINGS = ("waypoints", "goal")
CONFIG_VERSION = 1
#: env arguments that fix the flat observation's layout and scale (a driver pins them for the evaluation)
OBS_LAYOUT_KEYS = ("n_rays", "ray_range", "n_waypoints", "obs_distance_clip", "max_speed", "max_yaw_rate")


@dataclass
class TrainConfig:
    """Everything that defines one PPO training run (saved beside the model as JSON)."""

    obs: str = "waypoints"  # "waypoints" (sees the A* waypoints) or "goal" (goal + rays only)
    timesteps: int = 1_000_000
    seed: int = 0
    n_envs: int = 8
    map_sizes: tuple[int, int] = (8, 16)  # training map side drawn uniformly from this range (inclusive)
    density: float = 0.2  # obstacle density of the training and evaluation maps
    random_tasks: float = 0.0  # share of training episodes with a random start/goal pair (else corner to corner)
    time_limit: float = 60.0  # s per training episode
    terminate_on_collision: bool = True  # training episodes end at the first collision
    n_steps: int = 256  # rollout steps per env (a rollout is n_steps * n_envs transitions)
    batch_size: int = 128
    n_epochs: int = 10
    learning_rate: float = 3e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0
    net_arch: tuple[int, ...] = (64, 64)
    log_std_init: float = 0.0  # initial log std of the Gaussian policy
    # training-only overrides of the env's reward: a collision costs -2 (not -10) so the agent does not learn to stand still
    reward_weights: dict[str, float] = field(default_factory=lambda: {"collision": -2.0})
    eval_freq: int = 50_000  # timesteps between evaluations on held-out maps (0: none)
    eval_episodes: int = 10
    eval_size: int = 20  # side of the held-out evaluation maps
    eval_time_limit: float = 100.0  # s, the env's default: the same episodes the planners get
    torch_threads: int = 1
    env_overrides: dict[str, Any] = field(default_factory=dict)  # extra AGVGridEnv arguments (both train and eval)

    def validate(self) -> TrainConfig:
        """Check every field by the project's rules (:mod:`agv_aco.validate`); raise ValueError naming the bad one."""
        check_choice("obs", self.obs, OBS_SETTINGS)
        for name, low in (("timesteps", 1), ("n_envs", 1), ("n_steps", 2), ("batch_size", 2), ("n_epochs", 1),
                          ("eval_episodes", 1), ("eval_size", 2), ("torch_threads", 1)):
            check_int(name, getattr(self, name), low)
        check_int("seed", self.seed, 0, 2**31 - 1)
        check_int("eval_freq", self.eval_freq, 0)
        lo, hi = Pair(Int(2, 10_000), "a (low, high) pair").check("map_sizes", self.map_sizes)
        if lo > hi:
            raise ValueError(f"option map_sizes must have low <= high, got {self.map_sizes!r}")
        check_real("random_tasks", self.random_tasks, 0.0, 1.0)
        check_real("density", self.density, 0.0, 0.9, high_open=True)
        for name in ("time_limit", "eval_time_limit", "learning_rate", "clip_range"):
            check_real(name, getattr(self, name), 0.0, low_open=True)
        for name in ("gamma", "gae_lambda"):
            check_real(name, getattr(self, name), 0.0, 1.0, low_open=True)
        check_real("ent_coef", self.ent_coef, 0.0)
        check_real("log_std_init", self.log_std_init)
        if (self.n_steps * self.n_envs) % self.batch_size:
            raise ValueError(f"batch_size ({self.batch_size}) must divide n_steps * n_envs ({self.n_steps * self.n_envs})")
        if not self.net_arch or any(int(u) < 1 for u in self.net_arch):
            raise ValueError(f"net_arch must be a non-empty list of positive layer sizes, got {self.net_arch!r}")
        return self

    def env_kwargs(self, training: bool) -> dict[str, Any]:
        """AGVGridEnv arguments of this setting (training: the shorter time limit and collision termination)."""
        kw: dict[str, Any] = {"planner": "astar" if self.obs == "waypoints" else None, "obs_mode": "flat"}
        kw.update(self.env_overrides)
        if training:
            kw.update(time_limit=self.time_limit, terminate_on_collision=self.terminate_on_collision)
            if self.reward_weights:
                kw["reward_weights"] = dict(self.reward_weights)
        else:
            kw.setdefault("time_limit", self.eval_time_limit)
        return kw

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        d = dataclasses.asdict(self)
        d["map_sizes"], d["net_arch"] = list(self.map_sizes), list(self.net_arch)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TrainConfig:
        """Inverse of :meth:`to_dict` (unknown keys are an error)."""
        names = {f.name for f in dataclasses.fields(cls)}
        bad = sorted(set(d) - names)
        if bad:
            raise ValueError(f"unknown TrainConfig key(s) {bad}")
        d = dict(d)
        if "map_sizes" in d:
            d["map_sizes"] = tuple(d["map_sizes"])
        if "net_arch" in d:
            d["net_arch"] = tuple(d["net_arch"])
        return cls(**d)
