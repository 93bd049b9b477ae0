"""Trained policies as drivers: load a PPO or SAC model with its training config and drive the env with it.

``load_driver(path)`` returns a :class:`PolicyDriver` (``needs_plan``, ``env_kwargs``, ``reset()``,
``act(obs)``); :func:`register_driver_kinds` makes ``ppo:PATH[:key=value...]`` and ``sac:PATH[...]``
specs available to ``agv-aco evaluate`` and :func:`envs.eval.rollout.rollout` (the prefix must name
the model's algorithm). stable-baselines3 and torch are imported only when a model is loaded.

The driver pins the env arguments that fix the observation (:data:`envs.rl.config.OBS_LAYOUT_KEYS`,
``obs_obstacles`` among them) and the other training ``env_overrides`` (the AGV's body and drive), over
the sweep's; the scene (:data:`envs.rl.config.SCENE_KEYS`: moving obstacles, episode length, planner)
is the evaluation's, so a model trained among 4 moving obstacles can be run in static scenes and back.
"""

from __future__ import annotations

import contextlib
import getpass
import json
import os
import re
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from agv_aco.planners import parse_planner_spec
from agv_aco.validate import Bool, Int, Maybe, String, check_fields, option, parse_fields, replace_fields
from envs.config import default_config
from envs.env import AGVGridEnv
from envs.eval.drivers import register_driver_kind
from envs.rl.config import ALGOS, OBS_LAYOUT_KEYS, SCENE_KEYS, TrainConfig
from envs.rl.wrappers import obs_scale


def config_path(model_path: str | Path) -> Path:
    """The JSON written beside a model file."""
    return Path(model_path).with_suffix(".json")


def log_path(model_path: str | Path) -> Path:
    """The learning-curve CSV written beside a model file."""
    return Path(model_path).with_suffix(".csv")


def best_path(model_path: str | Path) -> Path:
    """The best checkpoint on the held-out evaluation, saved beside the last model: ``OUT.best.zip``."""
    p = Path(model_path)
    return p.with_name(f"{p.stem}.best{p.suffix}")


class PolicyDriver:
    """A trained PPO or SAC policy as a driver: ``needs_plan``, ``env_kwargs``, ``reset()``, ``act(obs)`` (deterministic)."""

    def __init__(self, model: Any, cfg: TrainConfig, scale: np.ndarray, name: str = "ppo"):
        self.model, self.cfg, self.scale, self.name = model, cfg, np.asarray(scale, np.float32), name
        self.needs_plan: bool = cfg.obs == "waypoints"
        self.planner: str = "astar"  # the planner whose waypoints it was trained on (waypoints setting)
        self.deterministic = True
        # what fixes the observation layout (the evaluation decides the rest: episode length, planner, map)
        defaults = default_config()
        ek = {k: defaults[k] for k in OBS_LAYOUT_KEYS}
        ek.update({k: v for k, v in cfg.env_overrides.items() if k not in SCENE_KEYS})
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


PPODriver = PolicyDriver  # the name before SAC joined


_MODEL_CACHE: dict[tuple[str, float], tuple[Any, TrainConfig, np.ndarray]] = {}


@dataclass(frozen=True)
class PPODriverOptions:
    """The options of a ``ppo:PATH[:key=value...]`` or ``sac:PATH[:key=value...]`` spec."""

    deterministic: bool = option(True, Bool(), "act with the policy's mean action")
    torch_threads: int = option(1, Int(1, 64), "torch threads (1 is fastest on 2 cores)")
    planner: str | None = option(None, Maybe(String()), "waypoints setting: the planner spec whose path it drives")

    def __post_init__(self) -> None:
        check_fields(self)
        if self.planner is not None:
            parse_planner_spec(self.planner)


def load_driver(path: str | Path, options: dict | None = None, algo: str | None = None) -> PolicyDriver:
    """Load a model saved by :func:`envs.rl.train.train` (its ``.zip`` and ``.json``) as a :class:`PolicyDriver`.

    ``algo`` (``"ppo"``/``"sac"``), when given, must be the model's (its JSON's ``config.algo``).
    ``options`` (:class:`PPODriverOptions`): ``deterministic`` (default True: the policy's mean action),
    ``torch_threads`` (default 1), ``planner`` (waypoints setting: the planner spec whose path it drives in
    a sweep, default ``astar``). Loaded models are cached per path and modification time (a sweep loads
    each model once per process).
    """
    opts = replace_fields(PPODriverOptions(), dict(options or {}), what=f"the {algo or 'ppo'} driver")
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no {(algo or 'PPO').upper()} model at {path}")
    cpath = config_path(path)
    if not cpath.is_file():
        raise FileNotFoundError(f"no config {cpath} beside the model {path} (train() writes both)")
    key = (str(path.resolve()), path.stat().st_mtime)
    if key not in _MODEL_CACHE:
        meta = json.loads(cpath.read_text())
        cfg = TrainConfig.from_dict(meta["config"])
        set_torch_threads(opts.torch_threads)
        model = algo_class(cfg.algo).load(str(path), device="cpu")
        scale = obs_scale(AGVGridEnv(**cfg.env_kwargs(training=False)))
        if model.observation_space.shape != scale.shape:
            raise ValueError(f"model {path} expects observations of shape {model.observation_space.shape}, "
                             f"its config gives {scale.shape}")
        _MODEL_CACHE[key] = (model, cfg, scale)
    else:
        set_torch_threads(opts.torch_threads)
    model, cfg, scale = _MODEL_CACHE[key]
    if algo is not None and algo != cfg.algo:
        raise ValueError(f"model {path} is a {cfg.algo.upper()} model (its config); use {cfg.algo}:{path}, not {algo}:")
    driver = PolicyDriver(model, cfg, scale, name=f"{cfg.algo}:{path}")
    driver.deterministic = opts.deterministic
    if opts.planner is not None:
        if not driver.needs_plan:
            raise ValueError(f"model {path} is a goal-only policy (obs='goal'); it takes no planner option")
        driver.planner = opts.planner
    return driver


def algo_class(algo: str) -> Any:
    """The stable-baselines3 class of ``algo`` (``"ppo"`` or ``"sac"``)."""
    if algo not in ALGOS:
        raise ValueError(f"algo must be one of {', '.join(ALGOS)}, got {algo!r}")
    import stable_baselines3

    return getattr(stable_baselines3, algo.upper())


def _factory(algo: str, arg: str, options: dict[str, str]) -> PolicyDriver:
    if not arg:
        raise ValueError(f"a {algo} spec needs a model path: {algo}:PATH[.zip]")
    return load_driver(arg, parse_fields(PPODriverOptions, options, what=f"the {algo} driver"), algo=algo)


def ppo_driver_factory(arg: str, options: dict[str, str]) -> PolicyDriver:
    """The ``ppo:PATH[:key=value...]`` driver kind of the evaluation sweep; options as text, typed here."""
    return _factory("ppo", arg, options)


def sac_driver_factory(arg: str, options: dict[str, str]) -> PolicyDriver:
    """The ``sac:PATH[:key=value...]`` driver kind of the evaluation sweep; options as text, typed here."""
    return _factory("sac", arg, options)


def register_driver_kinds() -> None:
    """Register the ``ppo`` and ``sac`` driver kinds with the evaluation (:func:`envs.eval.drivers.register_driver_kind`)."""
    register_driver_kind("ppo", ppo_driver_factory)
    register_driver_kind("sac", sac_driver_factory)


def import_torch() -> None:
    """Import torch with ``torch._dynamo`` (which the optimisers import), removing the empty ``torchinductor_<user>``
    folder that this import makes in the system temp folder (nothing here compiles), so no run leaves it behind."""
    if "torch._dynamo" in sys.modules:
        return
    given = os.environ.get("TORCHINDUCTOR_CACHE_DIR")
    try:
        user = re.sub(r'[\\/:*?"<>|]', "_", getpass.getuser())
    except (KeyError, OSError):
        user = f"uid_{os.getuid()}"
    folder = Path(given or Path(tempfile.gettempdir()) / f"torchinductor_{user}")  # torch's default_cache_dir()
    existed = folder.exists()  # (importing torch._inductor to ask it would already make the folder)
    import torch._dynamo  # noqa: F401

    if existed:
        return
    for sub in sorted((p for p in folder.rglob("*") if p.is_dir()), key=lambda p: len(p.parts), reverse=True):
        with contextlib.suppress(OSError):
            sub.rmdir()
    with contextlib.suppress(OSError):
        folder.rmdir()
    if given is None and not folder.exists():
        os.environ.pop("TORCHINDUCTOR_CACHE_DIR", None)  # torch sets it on import; child processes would inherit it


def set_torch_threads(n: int) -> None:
    """``torch.set_num_threads(n)`` (1 is several times faster than 2 on the project's 2-core machines)."""
    import_torch()
    import torch

    if torch.get_num_threads() != n:
        torch.set_num_threads(n)
