"""Trained policies as drivers: load a PPO model with its training config and drive the env with it.

``load_driver(path)`` returns a :class:`PPODriver` (``needs_plan``, ``env_kwargs``, ``reset()``,
``act(obs)``); :func:`register_driver_kinds` makes ``ppo:PATH[:key=value...]`` specs available to
``agv-aco evaluate`` and :func:`envs.eval.rollout.rollout`. stable-baselines3 and torch are imported
only when a model is loaded.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from agv_aco.planners import parse_planner_spec
from agv_aco.validate import Bool, Int, Optional, Text, check_fields, option, parse_fields, replace_fields
from envs.config import default_config
from envs.env import AGVGridEnv
from envs.eval.drivers import register_driver_kind
from envs.rl.config import OBS_LAYOUT_KEYS, TrainConfig
from envs.rl.wrappers import obs_scale


def config_path(model_path: str | Path) -> Path:
    """The JSON written beside a model file."""
    return Path(model_path).with_suffix(".json")


def log_path(model_path: str | Path) -> Path:
    """The learning-curve CSV written beside a model file."""
    return Path(model_path).with_suffix(".csv")


class PPODriver:
    """A trained PPO policy as a driver: ``needs_plan``, ``env_kwargs``, ``reset()``, ``act(obs)`` (deterministic)."""

    def __init__(self, model: Any, cfg: TrainConfig, scale: np.ndarray, name: str = "ppo"):
        self.model, self.cfg, self.scale, self.name = model, cfg, np.asarray(scale, np.float32), name
        self.needs_plan: bool = cfg.obs == "waypoints"
        self.planner: str = "astar"  # the planner whose waypoints it was trained on (waypoints setting)
        self.deterministic = True
        # what fixes the observation layout (the evaluation decides the rest: episode length, planner, map)
        defaults = default_config()
        ek = {k: defaults[k] for k in OBS_LAYOUT_KEYS}
        ek.update({k: v for k, v in cfg.env_overrides.items() if k not in ("planner", "time_limit")})
        ek["obs_mode"] = "flat"
        self.env_kwargs: dict[str, Any] = ek

    def reset(self) -> None:
        """Nothing to forget: the MLP policy has no state."""

    def act(self, obs: Any) -> np.ndarray:
        """Normalised action for an unscaled flat observation of the env."""
        o = np.asarray(obs, dtype=np.float32)
        if o.shape != self.scale.shape:
            raise ValueError(f"observation of shape {o.shape} does not match the policy's {self.scale.shape}; "
                             f"build the env with driver.env_kwargs")
        action, _ = self.model.predict(o / self.scale, deterministic=self.deterministic)
        return np.asarray(action, dtype=np.float32)

    __call__ = act


_MODEL_CACHE: dict[tuple[str, float], tuple[Any, TrainConfig, np.ndarray]] = {}


@dataclass(frozen=True)
class PPODriverOptions:
    """The options of a ``ppo:PATH[:key=value...]`` spec."""

    deterministic: bool = option(True, Bool(), "act with the policy's mean action")
    torch_threads: int = option(1, Int(1, 64), "torch threads (1 is fastest on 2 cores)")
    planner: str | None = option(None, Optional(Text()), "waypoints setting: the planner spec whose path it drives")

    def __post_init__(self) -> None:
        check_fields(self)
        if self.planner is not None:
            parse_planner_spec(self.planner)


def load_driver(path: str | Path, options: dict | None = None) -> PPODriver:
    """Load a model saved by :func:`envs.rl.train.train` (its ``.zip`` and ``.json``) as a :class:`PPODriver`.

    ``options`` (:class:`PPODriverOptions`): ``deterministic`` (default True: the policy's mean action),
    ``torch_threads`` (default 1), ``planner`` (waypoints setting: the planner spec whose path it drives in
    a sweep, default ``astar``). Loaded models are cached per path and modification time (a sweep loads
    each model once per process).
    """
    opts = replace_fields(PPODriverOptions(), dict(options or {}), what="the ppo driver")
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no PPO model at {path}")
    cpath = config_path(path)
    if not cpath.is_file():
        raise FileNotFoundError(f"no config {cpath} beside the model {path} (train() writes both)")
    key = (str(path.resolve()), path.stat().st_mtime)
    if key not in _MODEL_CACHE:
        meta = json.loads(cpath.read_text())
        cfg = TrainConfig.from_dict(meta["config"])
        set_torch_threads(opts.torch_threads)
        from stable_baselines3 import PPO

        model = PPO.load(str(path), device="cpu")
        scale = obs_scale(AGVGridEnv(**cfg.env_kwargs(training=False)))
        if model.observation_space.shape != scale.shape:
            raise ValueError(f"model {path} expects observations of shape {model.observation_space.shape}, "
                             f"its config gives {scale.shape}")
        _MODEL_CACHE[key] = (model, cfg, scale)
    else:
        set_torch_threads(opts.torch_threads)
    model, cfg, scale = _MODEL_CACHE[key]
    driver = PPODriver(model, cfg, scale, name=f"ppo:{path}")
    driver.deterministic = opts.deterministic
    if opts.planner is not None:
        if not driver.needs_plan:
            raise ValueError(f"model {path} is a goal-only policy (obs='goal'); it takes no planner option")
        driver.planner = opts.planner
    return driver


def ppo_driver_factory(arg: str, options: dict[str, str]) -> PPODriver:
    """The ``ppo:PATH[:key=value...]`` driver kind of the evaluation sweep; options as text, typed here."""
    if not arg:
        raise ValueError("a ppo spec needs a model path: ppo:PATH[.zip]")
    return load_driver(arg, parse_fields(PPODriverOptions, options, what="the ppo driver"))


def register_driver_kinds() -> None:
    """Register the ``ppo`` driver kind with the evaluation (:func:`envs.eval.drivers.register_driver_kind`)."""
    register_driver_kind("ppo", ppo_driver_factory)


def set_torch_threads(n: int) -> None:
    """``torch.set_num_threads(n)`` (1 is several times faster than 2 on the project's 2-core machines)."""
    import torch

    if torch.get_num_threads() != n:
        torch.set_num_threads(n)
