"""RL baselines: train stable-baselines3 PPO on :class:`envs.AGVGridEnv` with random maps, load and drive it.

Two settings (``obs``):

* ``"waypoints"``: the env plans A* waypoints on every map and the agent sees the next K of them (plus
  the goal, its velocity, heading and rays): learned path tracking.
* ``"goal"``: no planner (``planner=None``); the agent sees only the goal, its velocity, heading and
  rays: end-to-end navigation.

Maps are seeded random maps (:func:`agv_aco.maps.random_map`) from disjoint seed ranges: training
maps from ``[TRAIN_SEED_BASE, VAL_SEED_BASE)``, the periodic evaluation during training from
``VAL_SEED_BASE + i`` and the final comparison (``scripts/compare_rl.py``) from ``TEST_SEED_BASE + i``::

    from envs.rl import TrainConfig, train, load_driver
    result = train(TrainConfig(obs="waypoints", timesteps=300_000, seed=0), "models/ppo_waypoints.zip")
    driver = load_driver("models/ppo_waypoints.zip")     # needs_plan, env_kwargs, reset(), act(obs)

``train`` writes ``PATH`` (the SB3 model), ``PATH`` with ``.json`` (the config and results) and
``PATH`` with ``.csv`` (the learning curve: one row per rollout, eval columns on evaluation rows).
stable-baselines3 and torch are imported only when training or loading.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from agv_aco.grid import GridMap
from agv_aco.maps import default_task, random_map
from envs.agv_grid import AGVGridEnv, default_config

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
        """Check every field; raise ValueError naming the bad one."""
        if self.obs not in OBS_SETTINGS:
            raise ValueError(f"obs must be one of {', '.join(OBS_SETTINGS)}, got {self.obs!r}")
        for name, low in (("timesteps", 1), ("n_envs", 1), ("n_steps", 2), ("batch_size", 2), ("n_epochs", 1),
                          ("eval_episodes", 1), ("eval_size", 2), ("torch_threads", 1)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < low:
                raise ValueError(f"{name} must be an integer >= {low}, got {v!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or not 0 <= self.seed < 2**31:
            raise ValueError(f"seed must be an integer in [0, 2**31), got {self.seed!r}")
        if isinstance(self.eval_freq, bool) or not isinstance(self.eval_freq, (int, np.integer)) or self.eval_freq < 0:
            raise ValueError(f"eval_freq must be an integer >= 0, got {self.eval_freq!r}")
        lo, hi = self.map_sizes
        if not (isinstance(lo, (int, np.integer)) and isinstance(hi, (int, np.integer)) and 2 <= lo <= hi):
            raise ValueError(f"map_sizes must be (low, high) integers with 2 <= low <= high, got {self.map_sizes!r}")
        if not 0.0 <= self.random_tasks <= 1.0:
            raise ValueError(f"random_tasks must be in [0, 1], got {self.random_tasks!r}")
        if not 0.0 <= self.density < 0.9:
            raise ValueError(f"density must be in [0, 0.9), got {self.density!r}")
        for name in ("time_limit", "eval_time_limit", "learning_rate", "clip_range"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive number, got {v!r}")
        for name in ("gamma", "gae_lambda"):
            v = getattr(self, name)
            if not 0.0 < v <= 1.0:
                raise ValueError(f"{name} must be in (0, 1], got {v!r}")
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


# --- env wrappers ----------------------------------------------------------------------------------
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


def connected_region(grid: GridMap, cell: tuple[int, int]) -> np.ndarray:
    """Boolean mask of the free cells 4-connected to ``cell`` (= connected under the no-corner-cutting rule)."""
    free = ~grid.occupancy
    h, w = free.shape
    seen = np.zeros((h, w), bool)
    seen[cell] = True
    stack = [cell]
    while stack:
        r, c = stack.pop()
        for rr, cc in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
            if 0 <= rr < h and 0 <= cc < w and free[rr, cc] and not seen[rr, cc]:
                seen[rr, cc] = True
                stack.append((rr, cc))
    return seen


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


def eval_maps(n: int, size: int = 20, density: float = 0.2, seed_base: int = TEST_SEED_BASE) -> list[tuple[int, GridMap]]:
    """``n`` held-out random maps ``(seed, map)`` with seeds ``seed_base + i`` (corner-to-corner tasks)."""
    return [(seed_base + i, random_map(size, size, density, seed=seed_base + i)) for i in range(int(n))]


# --- loading and driving ---------------------------------------------------------------------------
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


def load_driver(path: str | Path, options: dict | None = None) -> PPODriver:
    """Load a model saved by :func:`train` (its ``.zip`` and ``.json``) as a :class:`PPODriver`.

    ``options``: ``deterministic`` (default True: the policy's mean action), ``torch_threads`` (default 1),
    ``planner`` (waypoints setting: the planner spec whose path it drives in a sweep, default ``astar``).
    Loaded models are cached per path and modification time (a sweep loads each model once per process).
    """
    opts = dict(options or {})
    bad = sorted(set(opts) - {"deterministic", "torch_threads", "planner"})
    if bad:
        raise ValueError(f"ppo driver options are deterministic, torch_threads, planner; got unknown {bad}")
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
        set_torch_threads(int(opts.get("torch_threads", cfg.torch_threads)))
        from stable_baselines3 import PPO

        model = PPO.load(str(path), device="cpu")
        scale = obs_scale(AGVGridEnv(**cfg.env_kwargs(training=False)))
        if model.observation_space.shape != scale.shape:
            raise ValueError(f"model {path} expects observations of shape {model.observation_space.shape}, "
                             f"its config gives {scale.shape}")
        _MODEL_CACHE[key] = (model, cfg, scale)
    else:
        set_torch_threads(int(opts.get("torch_threads", 1)))
    model, cfg, scale = _MODEL_CACHE[key]
    driver = PPODriver(model, cfg, scale, name=f"ppo:{path}")
    driver.deterministic = bool(opts.get("deterministic", True))
    if "planner" in opts:
        if not driver.needs_plan:
            raise ValueError(f"model {path} is a goal-only policy (obs='goal'); it takes no planner option")
        driver.planner = str(opts["planner"])
    return driver


def ppo_driver_factory(arg: str, options: dict) -> PPODriver:
    """The ``ppo:PATH`` driver kind of the evaluation sweep (:func:`envs.rollout.register_driver_kind`)."""
    if not arg:
        raise ValueError("a ppo spec needs a model path: ppo:PATH[.zip]")
    return load_driver(arg, options)


def register() -> bool:
    """Register the ``ppo`` driver kind with :mod:`envs.rollout` (False when that module is absent)."""
    try:
        from envs.rollout import register_driver_kind
    except ImportError:
        return False
    register_driver_kind("ppo", ppo_driver_factory)
    return True


def set_torch_threads(n: int) -> None:
    """``torch.set_num_threads(n)`` (1 is several times faster than 2 on the project's 2-core machines)."""
    import torch

    if torch.get_num_threads() != n:
        torch.set_num_threads(n)


# --- the project's own small evaluation harness ---------------------------------------------------
RECORD_KEYS = ("success", "collisions", "contact_time_s", "time_s", "min_clearance", "mean_clearance",
               "distance_travelled", "path_length", "turns", "max_path_deviation")


def run_episode(env: AGVGridEnv, act: Callable[[np.ndarray], np.ndarray], reset: Callable[[], None],
                grid: GridMap, waypoints: Sequence | None = None, seed: int = 0) -> dict[str, Any]:
    """Drive one episode on ``grid`` (corner to corner) with ``act``; return the metrics of the last info."""
    opts: dict[str, Any] = {"map": grid}
    if waypoints is not None:
        opts["waypoints"] = [tuple(map(int, c)) for c in waypoints]
    obs, info = env.reset(seed=seed, options=opts)
    reset()
    while True:
        obs, _, terminated, truncated, info = env.step(act(obs))
        if terminated or truncated:
            break
    rec = {"success": bool(info["is_success"])}
    for k in RECORD_KEYS[1:]:
        rec[k] = float(info.get(k, math.nan))
    rec["collisions"] = int(info["collisions"])
    return rec


def evaluate_driver(driver: PPODriver, maps: Iterable[tuple[int, GridMap]], time_limit: float = 100.0,
                    planner: str = "astar") -> list[dict[str, Any]]:
    """Episodes of a PPO driver on ``maps`` (``(seed, map)``); waypoints from ``planner`` when it needs them."""
    from agv_aco.planners import plan

    env = AGVGridEnv(**driver.env_kwargs, time_limit=time_limit, planner=planner if driver.needs_plan else None)
    out = []
    for seed, grid in maps:
        wp = None
        if driver.needs_plan:
            s, g = default_task(grid)
            res = plan(grid, s, g, planner=planner, seed=seed)
            if not res.success:
                continue
            wp = res.path
        rec = run_episode(env, driver.act, driver.reset, grid, wp, seed=seed)
        rec["map_seed"] = seed
        out.append(rec)
    env.close()
    return out


def summarise(records: Sequence[dict[str, Any]]) -> dict[str, float]:
    """Success rate, mean collisions, mean time to goal (successes), mean min/mean clearance."""
    n = len(records)
    if n == 0:
        return {"episodes": 0}
    succ = [r for r in records if r["success"]]
    return {
        "episodes": n,
        "success_rate": len(succ) / n,
        "collisions": float(np.mean([r["collisions"] for r in records])),
        "collision_free_rate": float(np.mean([r["collisions"] == 0 for r in records])),
        "time_to_goal_s": float(np.mean([r["time_s"] for r in succ])) if succ else math.nan,
        "min_clearance": float(np.mean([r["min_clearance"] for r in records])),
        "mean_clearance": float(np.mean([r["mean_clearance"] for r in records])),
    }


# --- training --------------------------------------------------------------------------------------
LOG_COLUMNS = ("timesteps", "wall_s", "episodes", "ep_reward", "ep_length", "success_rate", "collisions",
               "eval_success_rate", "eval_collisions", "eval_time_to_goal_s", "eval_min_clearance")


def _callback(cfg: TrainConfig, csv_file: Path, driver_of: Callable[[Any], PPODriver]) -> Any:
    """An SB3 callback: one CSV row per rollout, held-out evaluation every ``eval_freq`` timesteps."""
    from stable_baselines3.common.callbacks import BaseCallback

    val_maps = eval_maps(cfg.eval_episodes, cfg.eval_size, cfg.density, VAL_SEED_BASE) if cfg.eval_freq else []

    class _Log(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.t0 = time.perf_counter()
            self.next_eval = cfg.eval_freq
            self.pending: dict[str, float] = {}
            self.episodes = 0
            self.last_eval: dict[str, float] = {}
            self.last_eval_step = -1
            self.eval_wall = 0.0
            self.fh = csv_file.open("w", newline="")
            self.writer = csv.DictWriter(self.fh, fieldnames=LOG_COLUMNS)
            self.writer.writeheader()

        def _on_step(self) -> bool:
            for info in self.locals.get("infos", []):
                if "episode" in info:
                    self.episodes += 1
            return True

        def evaluate(self) -> None:
            t = time.perf_counter()
            s = summarise(evaluate_driver(driver_of(self.model), val_maps, cfg.eval_time_limit))
            self.eval_wall += time.perf_counter() - t
            self.pending = {"eval_success_rate": s["success_rate"], "eval_collisions": s["collisions"],
                            "eval_time_to_goal_s": s["time_to_goal_s"], "eval_min_clearance": s["min_clearance"]}
            self.last_eval = dict(self.pending, timesteps=self.num_timesteps)
            self.last_eval_step = self.num_timesteps

        def _on_rollout_end(self) -> None:
            if cfg.eval_freq and self.num_timesteps >= self.next_eval:
                self.evaluate()
                while self.next_eval <= self.num_timesteps:
                    self.next_eval += cfg.eval_freq
            buf = list(self.model.ep_info_buffer)
            row: dict[str, Any] = {"timesteps": self.num_timesteps, "wall_s": round(time.perf_counter() - self.t0, 2),
                                   "episodes": self.episodes}
            if buf:
                row.update(ep_reward=float(np.mean([e["r"] for e in buf])), ep_length=float(np.mean([e["l"] for e in buf])),
                           success_rate=float(np.mean([e["is_success"] for e in buf])),
                           collisions=float(np.mean([e["collisions"] for e in buf])))
            row.update(self.pending)
            self.pending = {}
            self.writer.writerow({k: (f"{v:.4g}" if isinstance(v, float) else v) for k, v in row.items()})
            self.fh.flush()

        def _on_training_end(self) -> None:
            if cfg.eval_freq and self.last_eval_step != self.num_timesteps:  # a final evaluation
                self.evaluate()
                row = {"timesteps": self.num_timesteps, "wall_s": round(time.perf_counter() - self.t0, 2),
                       "episodes": self.episodes, **self.pending}
                self.writer.writerow({k: (f"{v:.4g}" if isinstance(v, float) else v) for k, v in row.items()})
            self.fh.close()

    return _Log()


def build_model(cfg: TrainConfig, verbose: int = 0) -> Any:
    """A seeded SB3 PPO model on ``cfg.n_envs`` vectorised training envs (DummyVecEnv)."""
    cfg.validate()
    set_torch_threads(cfg.torch_threads)
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv

    venv = make_vec_env(lambda: make_train_env(cfg), n_envs=cfg.n_envs, seed=cfg.seed, vec_env_cls=DummyVecEnv,
                        monitor_kwargs={"info_keywords": ("is_success", "collisions")})
    return PPO("MlpPolicy", venv, n_steps=cfg.n_steps, batch_size=cfg.batch_size, n_epochs=cfg.n_epochs,
               learning_rate=cfg.learning_rate, gamma=cfg.gamma, gae_lambda=cfg.gae_lambda, clip_range=cfg.clip_range,
               ent_coef=cfg.ent_coef, policy_kwargs={"net_arch": list(cfg.net_arch), "log_std_init": cfg.log_std_init},
               seed=cfg.seed, device="cpu", verbose=verbose)


def train(cfg: TrainConfig, out: str | Path, verbose: int = 0) -> dict[str, Any]:
    """Train PPO per ``cfg``; save the model to ``out`` (.zip), its config/results JSON and learning-curve CSV."""
    cfg.validate()
    out = Path(out)
    if out.suffix != ".zip":
        raise ValueError(f"--out must be a .zip path (stable-baselines3 model), got {str(out)!r}")
    out.parent.mkdir(parents=True, exist_ok=True)
    model = build_model(cfg, verbose=verbose)
    scale = obs_scale(AGVGridEnv(**cfg.env_kwargs(training=False)))

    def driver_of(m: Any) -> PPODriver:
        return PPODriver(m, cfg, scale)

    cb = _callback(cfg, log_path(out), driver_of)
    t0, c0 = time.perf_counter(), time.process_time()
    model.learn(total_timesteps=cfg.timesteps, callback=cb, progress_bar=False)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    model.save(str(out))
    import stable_baselines3
    import torch

    result = {
        "version": CONFIG_VERSION, "config": cfg.to_dict(), "timesteps": int(model.num_timesteps),
        "wall_s": round(wall, 2), "cpu_s": round(cpu, 2), "eval_wall_s": round(cb.eval_wall, 2), "episodes": cb.episodes,
        "final_eval": cb.last_eval, "stable_baselines3": stable_baselines3.__version__, "torch": torch.__version__,
        "torch_threads": torch.get_num_threads(), "model": out.name, "log": log_path(out).name,
    }
    config_path(out).write_text(json.dumps(result, indent=2) + "\n")
    model.get_env().close()
    return result


register()
