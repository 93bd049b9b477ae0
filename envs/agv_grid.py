"""AGVGridEnv: a pymunk rigid-body AGV that drives on the grid world and tracks a planner's waypoints."""

from __future__ import annotations

import copy
import math
import os
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from agv_aco.grid import Cell, GridMap
from agv_aco.maps import default_map, default_task, load_map, random_map
from agv_aco.planners import plan, planner_info, planner_names
from envs.physics import AGVSpec, World
from envs.render import (
    AGV,
    AGV_FRONT,
    GOAL,
    NEXT,
    PATH,
    RAY,
    START,
    TRACE,
    Canvas,
)
from envs.sensors import footprint_clearance, footprint_corners, observe_into

#: reward weights: per metre of potential gain, per new collision, per second in contact, per second, at the goal
DEFAULT_REWARD_WEIGHTS: dict[str, float] = {"progress": 1.0, "collision": -10.0, "contact": -1.0, "time": -0.1, "goal": 10.0}

_DEFAULTS: dict[str, Any] = {
    "map": None,  # GridMap | map file path | {"size": 20 or (h, w), "density": 0.2, "cell_size": 1.0} | None (default map)
    "start": None,  # (row, col); negative values count from the far edge; None: the map's top-left cell
    "goal": None,  # (row, col); None: the bottom-right cell
    "waypoints": None,  # a path of (row, col) cells from start to goal; overrides `planner`
    "planner": "astar",  # an agv_aco planner name that plans on reset, or None for goal-only driving
    "planner_options": None,  # dict of options for the planner
    "footprint": (0.6, 0.4),  # AGV length x width (m)
    "mass": 20.0,  # kg
    "max_speed": 1.0,  # m/s
    "max_yaw_rate": 1.5,  # rad/s
    "max_accel": 1.5,  # m/s^2
    "max_yaw_accel": 6.0,  # rad/s^2
    "traction": 1.0,  # floor friction coefficient of the drive
    "n_rays": 16,  # range-finder rays, evenly spread over 360 degrees from the heading
    "ray_range": 5.0,  # m
    "n_waypoints": 5,  # K: next waypoints in the observation
    "physics_dt": 0.02,  # s per physics substep
    "frame_skip": 5,  # physics substeps per env step (default step: 0.1 s)
    "time_limit": 100.0,  # simulated seconds before truncation
    "terminate_on_collision": False,
    "goal_tolerance": 0.2,  # m, centre to goal cell centre
    "waypoint_tolerance": 0.15,  # m, a waypoint this close counts as passed
    "reward_weights": None,  # dict overriding DEFAULT_REWARD_WEIGHTS
    "obs_mode": "flat",  # "flat" (float32 Box) or "dict"
    "obs_distance_clip": 10.0,  # m, goal/waypoint vectors longer than this are shortened to it
    "init_noise": (0.0, 0.0),  # uniform start noise: (position m per axis, heading rad)
    "render_mode": None,
    "render_cell_px": 24,  # pixels per cell in rgb_array frames
}


def default_config() -> dict[str, Any]:
    """A copy of the constructor defaults of :class:`AGVGridEnv` (see its docstring for each one)."""
    return copy.deepcopy(_DEFAULTS)


def _number(name: str, value: Any, low: float, high: float = math.inf, low_open: bool = True) -> float:
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool) and math.isfinite(value)
    if ok:
        ok = (value > low if low_open else value >= low) and value <= high
    if not ok:
        rng = f"{'(' if low_open else '['}{low:g}, {high:g}{']' if math.isfinite(high) else ')'}"
        raise ValueError(f"{name} must be a finite number in {rng}, got {value!r}")
    return float(value)


def _integer(name: str, value: Any, low: int, high: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low or (high is not None and value > high):
        top = f"..{high}" if high is not None else " or more"
        raise ValueError(f"{name} must be an integer {low}{top}, got {value!r}")
    return int(value)


def _wrap(a: float) -> float:
    return math.remainder(a, math.tau)


class AGVGridEnv(gym.Env):
    """A differential-drive AGV with a rigid rectangular footprint tracking a planned path on a grid map.

    ## Description

    The world is the planning core's grid map (:class:`agv_aco.grid.GridMap`): blocked cells are
    static pymunk boxes and the map is walled in. The AGV is a dynamic pymunk rectangle (default
    0.6 m x 0.4 m, 20 kg) with floor friction and differential drive (see :mod:`envs.physics`). On
    reset the env takes the waypoints it is given or plans them with an ``agv_aco`` planner (A* by
    default) from the start cell to the goal cell; the task is to drive to the goal along them
    without touching an obstacle. Coordinates are the paper's frame: origin at the map's lower-left
    corner, x right, y up, metres (cell centre ``x = (col + 0.5) l``, ``y = (H - row - 0.5) l``).

    ## Action Space

    ``Box(-1, 1, (2,), float32)``: normalised commands ``[speed, yaw_rate]``, scaled by
    ``max_speed`` and ``max_yaw_rate`` (positive yaw = counter-clockwise). Commands are held for
    ``frame_skip`` physics substeps and rate limited by ``max_accel`` and ``max_yaw_accel``.

    ## Observation Space

    ``obs_mode="flat"`` (default): a float32 ``Box`` of ``2 + 2K + 4 + n_rays`` values, in order

    ==========  =====================================================================================
    goal        goal cell centre in the body frame (x forward, y left), m, clipped to ``obs_distance_clip``
    waypoints   next K waypoints (cell centres) in the body frame, m, (x, y) pairs; padded with the goal
    velocity    forward speed (m/s) and yaw rate (rad/s) of the body
    heading     cos and sin of the heading in the map frame
    rays        ranges (m, at most ``ray_range``) of ``n_rays`` rays from the centre, at heading + 2 pi k / n
    ==========  =====================================================================================

    ``obs_mode="dict"``: a ``Dict`` with those five keys (``waypoints`` flat, (x0, y0, x1, y1, ...)). Without
    waypoints (``planner=None``) every waypoint is the goal. ``env.unwrapped.obs_slices`` gives the
    flat layout.

    ## Rewards

    Per step, with the weights of ``reward_weights`` (defaults in ``DEFAULT_REWARD_WEIGHTS``)::

        progress * (phi(s') - phi(s))     potential-based, phi = -(path length still to go from the
                                          AGV's projection on the path + its distance to that point);
                                          goal-only: phi = -distance to the goal
      + collision * new collisions        a collision is the start of a period of contact
      + contact * seconds in contact
      + time * step seconds               time cost
      + goal                              once, when the goal is reached

    ## Starting State

    The AGV rests at the start cell's centre facing the first waypoint after the start (or the goal),
    plus uniform noise of ``init_noise = (position m, heading rad)`` drawn from ``self.np_random``
    (redrawn until the footprint is clear). Random maps are drawn from ``self.np_random`` too.

    ## Episode End

    ``terminated`` when the centre is within ``goal_tolerance`` of the goal cell's centre
    (``info["is_success"]``) or, with ``terminate_on_collision``, at the first collision.
    ``truncated`` when ``time_limit`` simulated seconds have passed.

    ## Info

    ``is_success``, ``collisions`` (count), ``contact_time_s``, ``in_contact``, ``clearance`` (m,
    footprint to the nearest obstacle square or wall, now), ``min_clearance`` and ``mean_clearance``
    (over the episode's steps), ``distance_travelled`` (m), ``waypoint_index`` (waypoints passed,
    i.e. the index of the next one; the start counts as passed), ``n_waypoints``, ``path_length`` (m),
    ``path_progress`` (m along the path), ``path_deviation`` and ``max_path_deviation`` (m from the
    AGV's centre to its projection on the path, now and over the episode; 0 goal-only), ``turns``
    (direction changes of the driven trajectory, counted on its 8-way quantised direction of travel
    like the plan's turns), ``pose`` ``(x, y, heading)`` in the paper's frame, ``velocity``
    ``(speed, yaw_rate)``, ``time_s``.

    ## Arguments

    See :func:`default_config` for every argument and its default: ``map`` (a ``GridMap``, a map
    file path, or random-map settings ``{"size": 20 or (h, w), "density": 0.2, "cell_size": 1.0}``
    drawn at each reset), ``start``/``goal`` cells, ``waypoints`` or ``planner`` and
    ``planner_options``, ``footprint``, ``mass``, drive limits, ``n_rays``, ``ray_range``,
    ``n_waypoints``, ``physics_dt``, ``frame_skip``, ``time_limit``, ``terminate_on_collision``,
    tolerances, ``reward_weights``, ``obs_mode``, ``render_mode`` ("rgb_array" or "human").
    ``reset(options=...)`` takes ``map``, ``start``, ``goal`` and ``waypoints`` for one episode (a
    ``map`` without ``waypoints`` drops the configured waypoints: the planner plans on it).

    ## Version History

    * v0: initial version.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 10}

    def __init__(self, **kwargs: Any):
        unknown = sorted(set(kwargs) - set(_DEFAULTS))
        if unknown:
            raise TypeError(f"unknown argument(s) {', '.join(unknown)}; expected some of {', '.join(_DEFAULTS)}")
        cfg = default_config()
        cfg.update(kwargs)
        self.config = cfg
        fp = cfg["footprint"]
        if not isinstance(fp, (tuple, list, np.ndarray)) or len(fp) != 2:
            raise ValueError(f"footprint must be a (length, width) pair in metres, got {fp!r}")
        self.spec_agv = AGVSpec(
            length=_number("footprint length", fp[0], 0.0), width=_number("footprint width", fp[1], 0.0),
            mass=_number("mass", cfg["mass"], 0.0), max_speed=_number("max_speed", cfg["max_speed"], 0.0),
            max_yaw_rate=_number("max_yaw_rate", cfg["max_yaw_rate"], 0.0),
            max_accel=_number("max_accel", cfg["max_accel"], 0.0),
            max_yaw_accel=_number("max_yaw_accel", cfg["max_yaw_accel"], 0.0),
            traction=_number("traction", cfg["traction"], 0.0),
        )
        self.n_rays = _integer("n_rays", cfg["n_rays"], 1, 1024)
        self.ray_range = _number("ray_range", cfg["ray_range"], 0.0)
        self.n_waypoints = _integer("n_waypoints", cfg["n_waypoints"], 1, 1000)
        self.physics_dt = _number("physics_dt", cfg["physics_dt"], 0.0, 0.1)
        self.frame_skip = _integer("frame_skip", cfg["frame_skip"], 1, 1000)
        self.step_dt = self.physics_dt * self.frame_skip
        self.time_limit = _number("time_limit", cfg["time_limit"], 0.0)
        self.goal_tolerance = _number("goal_tolerance", cfg["goal_tolerance"], 0.0)
        self.waypoint_tolerance = _number("waypoint_tolerance", cfg["waypoint_tolerance"], 0.0, low_open=False)
        self.obs_distance_clip = _number("obs_distance_clip", cfg["obs_distance_clip"], 0.0)
        self.terminate_on_collision = bool(cfg["terminate_on_collision"])
        thin = min(self.spec_agv.length, self.spec_agv.width)
        if self.spec_agv.max_speed * self.physics_dt > 0.25 * thin:
            raise ValueError(
                f"max_speed * physics_dt must be <= a quarter of the footprint's width ({0.25 * thin:g} m) so the AGV "
                f"cannot tunnel through obstacles, got {self.spec_agv.max_speed} * {self.physics_dt}; lower physics_dt"
            )
        noise = cfg["init_noise"]
        if not isinstance(noise, (tuple, list)) or len(noise) != 2:
            raise ValueError(f"init_noise must be a (position m, heading rad) pair, got {noise!r}")
        self.init_noise = (_number("init_noise position", noise[0], 0.0, low_open=False),
                           _number("init_noise heading", noise[1], 0.0, math.pi, low_open=False))
        weights = dict(DEFAULT_REWARD_WEIGHTS)
        rw = cfg["reward_weights"] or {}
        if not isinstance(rw, dict):
            raise ValueError(f"reward_weights must be a dict with keys among {sorted(weights)}, got {rw!r}")
        bad = sorted(set(rw) - set(weights))
        if bad:
            raise ValueError(f"reward_weights has unknown key(s) {bad}; expected some of {sorted(weights)}")
        for k, v in rw.items():
            weights[k] = _number(f"reward_weights[{k!r}]", v, -math.inf)
        self.reward_weights = weights
        if cfg["obs_mode"] not in ("flat", "dict"):
            raise ValueError(f"obs_mode must be 'flat' or 'dict', got {cfg['obs_mode']!r}")
        self.obs_mode = cfg["obs_mode"]
        self.planner = cfg["planner"]
        if self.planner is not None and self.planner not in planner_names():
            raise ValueError(f"planner must be None or one of {planner_names()}, got {self.planner!r}")
        po = cfg["planner_options"] or {}
        if not isinstance(po, dict):
            raise ValueError(f"planner_options must be a dict, got {po!r}")
        self.planner_options = dict(po)
        if cfg["render_mode"] is not None and cfg["render_mode"] not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {cfg['render_mode']!r}")
        self.render_mode = cfg["render_mode"]
        self.render_cell_px = _integer("render_cell_px", cfg["render_cell_px"], 1, 200)

        self._map_source = self._parse_map(cfg["map"], "map")
        self.grid: GridMap = self._map_source if isinstance(self._map_source, GridMap) else self._draw_random_map(
            self._map_source, np.random.default_rng(0), None, None)  # a placeholder until reset
        self._start_cfg = self._parse_cell_arg(cfg["start"], "start")
        self._goal_cfg = self._parse_cell_arg(cfg["goal"], "goal")
        self._waypoints_cfg = self._parse_path_arg(cfg["waypoints"], "waypoints")
        if isinstance(self._map_source, GridMap):  # validate fixed-map arguments now, naming the parameter
            self._resolve_task(self.grid, self._start_cfg, self._goal_cfg, self._waypoints_cfg)

        self._angles = np.linspace(0.0, 2.0 * math.pi, self.n_rays, endpoint=False)
        self._build_spaces()
        self._plan_cache: dict = {}
        self.world: World | None = None
        self._fig = None
        self._pending_reset = True

    # --- argument parsing ------------------------------------------------------------------------
    @staticmethod
    def _parse_map(value: Any, name: str) -> GridMap | dict:
        if value is None:
            return default_map()
        if isinstance(value, GridMap):
            return value
        if isinstance(value, (str, os.PathLike)):
            return load_map(value)
        if isinstance(value, dict):
            bad = sorted(set(value) - {"size", "density", "cell_size"})
            if bad:
                raise ValueError(f"{name} random-map settings take keys size, density, cell_size; got unknown {bad}")
            size = value.get("size", 20)
            hw = (size, size) if isinstance(size, (int, np.integer)) else tuple(size)
            if len(hw) != 2:
                raise ValueError(f"{name}['size'] must be an integer or a (height, width) pair, got {size!r}")
            h, w = (_integer(f"{name}['size']", v, 2, 10000) for v in hw)
            density = _number(f"{name}['density']", value.get("density", 0.2), 0.0, 0.9, low_open=False)
            cs = _number(f"{name}['cell_size']", value.get("cell_size", 1.0), 0.0)
            return {"size": (h, w), "density": density, "cell_size": cs}
        raise ValueError(f"{name} must be a GridMap, a map file path, a dict of random-map settings or None, got {value!r}")

    @staticmethod
    def _parse_cell_arg(value: Any, name: str) -> Cell | None:
        if value is None:
            return None
        try:
            r, c = value
            if isinstance(r, bool) or isinstance(c, bool) or int(r) != r or int(c) != c:
                raise TypeError
            return int(r), int(c)
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be a (row, col) pair of integers or None, got {value!r}") from None

    @staticmethod
    def _parse_path_arg(value: Any, name: str) -> list[Cell] | None:
        if value is None:
            return None
        try:
            arr = np.asarray(value)
            if arr.ndim != 2 or arr.shape[1] != 2 or len(arr) < 1 or not np.all(arr == np.round(arr)):
                raise TypeError
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be a list of (row, col) integer cells, got {value!r}") from None
        return [(int(r), int(c)) for r, c in arr]

    @staticmethod
    def _norm_cell(grid: GridMap, cell: Cell) -> Cell:
        r, c = cell
        return (r + grid.height if r < 0 else r, c + grid.width if c < 0 else c)

    def _resolve_task(self, grid: GridMap, start: Cell | None, goal: Cell | None,
                      waypoints: list[Cell] | None) -> tuple[Cell, Cell, list[Cell] | None]:
        d_start, d_goal = default_task(grid)
        if waypoints is not None:
            for i, cell in enumerate(waypoints):
                grid.check_cell(self._norm_cell(grid, cell), f"waypoints[{i}]")
            waypoints = [self._norm_cell(grid, c) for c in waypoints]
            start = waypoints[0] if start is None else start
            goal = waypoints[-1] if goal is None else goal
        start = grid.check_cell(self._norm_cell(grid, d_start if start is None else start), "start")
        goal = grid.check_cell(self._norm_cell(grid, d_goal if goal is None else goal), "goal")
        if waypoints is not None and (waypoints[0] != start or waypoints[-1] != goal):
            raise ValueError(f"waypoints must run from start {start} to goal {goal}, got {waypoints[0]} .. {waypoints[-1]}")
        return start, goal, waypoints

    @staticmethod
    def _draw_random_map(src: dict, rng: np.random.Generator, start: Cell | None, goal: Cell | None) -> GridMap:
        h, w = src["size"]
        s = (0, 0) if start is None else start
        g = (h - 1, w - 1) if goal is None else goal
        return random_map(h, w, src["density"], seed=rng, start=s, goal=g, cell_size=src["cell_size"])

    # --- spaces ----------------------------------------------------------------------------------
    def _build_spaces(self) -> None:
        k, n, dc = self.n_waypoints, self.n_rays, self.obs_distance_clip
        s = self.spec_agv
        parts = {
            "goal": (np.full(2, -dc), np.full(2, dc)),
            "waypoints": (np.full(2 * k, -dc), np.full(2 * k, dc)),
            "velocity": (np.array([-s.max_speed, -s.max_yaw_rate]), np.array([s.max_speed, s.max_yaw_rate])),
            "heading": (np.full(2, -1.0), np.full(2, 1.0)),
            "rays": (np.zeros(n), np.full(n, self.ray_range)),
        }
        self.obs_slices: dict[str, slice] = {}
        i = 0
        for key, (lo, _hi) in parts.items():
            self.obs_slices[key] = slice(i, i + len(lo))
            i += len(lo)
        low = np.concatenate([p[0] for p in parts.values()]).astype(np.float32)
        high = np.concatenate([p[1] for p in parts.values()]).astype(np.float32)
        self._obs_low, self._obs_high = low, high
        self.action_space = spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
        if self.obs_mode == "flat":
            self.observation_space = spaces.Box(low, high, dtype=np.float32)
        else:
            self.observation_space = spaces.Dict({
                key: spaces.Box(lo.astype(np.float32), hi.astype(np.float32), dtype=np.float32)
                for key, (lo, hi) in parts.items()
            })

    # --- reset -----------------------------------------------------------------------------------
    default_config = staticmethod(default_config)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        """Start an episode; ``options`` may hold ``map``, ``start``, ``goal`` and ``waypoints`` for this episode."""
        super().reset(seed=seed)
        options = dict(options or {})
        bad = sorted(set(options) - {"map", "start", "goal", "waypoints"})
        if bad:
            raise ValueError(f"reset options take keys map, start, goal, waypoints; got unknown {bad}")
        start_arg = self._parse_cell_arg(options["start"], "options['start']") if "start" in options else self._start_cfg
        goal_arg = self._parse_cell_arg(options["goal"], "options['goal']") if "goal" in options else self._goal_cfg
        if "waypoints" in options:
            wp_arg = self._parse_path_arg(options["waypoints"], "options['waypoints']")
        else:  # a new map without new waypoints: plan (or go goal-only) rather than reuse the configured path
            wp_arg = None if "map" in options else self._waypoints_cfg
        src = self._parse_map(options["map"], "options['map']") if "map" in options else self._map_source
        if isinstance(src, GridMap):
            grid = src
        else:
            h, w = src["size"]
            s = self._norm_cell(GridMap(np.zeros((h, w), bool)), start_arg) if start_arg is not None else None
            g = self._norm_cell(GridMap(np.zeros((h, w), bool)), goal_arg) if goal_arg is not None else None
            if wp_arg is not None:
                s, g = s or wp_arg[0], g or wp_arg[-1]
            grid = self._draw_random_map(src, self.np_random, s, g)
        start, goal, path = self._resolve_task(grid, start_arg, goal_arg, wp_arg)
        if path is None and self.planner is not None:
            path = self._plan(grid, start, goal)
        self.grid, self.start, self.goal = grid, start, goal
        self.path: list[Cell] | None = path
        self._setup_path()

        sx, sy = grid.centre(start)
        target = self._path_xy[1] if self._path_xy is not None and len(self._path_xy) > 1 else grid.centre(goal)
        heading = math.atan2(target[1] - sy, target[0] - sx) if (target[0], target[1]) != (sx, sy) else 0.0
        x, y = sx, sy
        pn, hn = self.init_noise
        if pn > 0 or hn > 0:
            for _ in range(100):
                x = sx + float(self.np_random.uniform(-pn, pn))
                y = sy + float(self.np_random.uniform(-pn, pn))
                th = heading + float(self.np_random.uniform(-hn, hn))
                if footprint_clearance(grid.occupancy, grid.cell_size, x, y, th, self.spec_agv.length,
                                       self.spec_agv.width) > 0.02:
                    heading = th
                    break
            else:
                x, y = sx, sy
        if self.world is None:
            self.world = World(grid, self.spec_agv, self.physics_dt, (x, y, heading))
        else:
            self.world.build(grid, (x, y, heading))
        self._steps = 0
        self._last_xy = (x, y)
        self._distance = 0.0
        self._turns = 0
        self._stable_oct: int | None = None
        self._cand_oct: int | None = None
        self._cand_dist = 0.0
        self._trace = [(x, y)]
        self._last_collisions = 0
        self._last_contact = 0.0
        self._success = False
        self._update_progress(x, y)
        self._dev = self._max_dev = self._deviation(x, y)
        self._phi = self._potential(x, y)
        c = self._clearance(x, y, heading)
        self._min_clear, self._sum_clear, self._n_clear = c, c, 1
        self._clear_now = c
        self._pending_reset = False
        obs = self._observe(x, y, heading)
        if self.render_mode == "human":
            self.render()
        return obs, self._info(x, y, heading)

    def _plan(self, grid: GridMap, start: Cell, goal: Cell) -> list[Cell]:
        seeded = planner_info(self.planner).seeded
        key = (grid.occupancy.tobytes(), grid.shape, start, goal, self.planner, repr(sorted(self.planner_options.items())))
        if not seeded and key in self._plan_cache:
            return list(self._plan_cache[key])
        kwargs = dict(self.planner_options)
        if seeded:
            kwargs["seed"] = int(self.np_random.integers(2**31 - 1))
        res = plan(grid, start, goal, planner=self.planner, **kwargs)
        if not res.success:
            raise ValueError(f"planner {self.planner!r} found no path from {start} to {goal} on {grid!r}: {res.reason}")
        if not seeded:
            if len(self._plan_cache) > 256:
                self._plan_cache.clear()
            self._plan_cache[key] = list(res.path)
        return list(res.path)

    def _setup_path(self) -> None:
        gx, gy = self.grid.centre(self.goal)
        self._goal_xy = (gx, gy)
        self._goal_arr = np.array([gx, gy])
        if self.path is None:
            self._path_xy = None
            self._wp = np.array([[gx, gy]])
            self._arc = [0.0]
            self._seglen = []
            self._path_len = 0.0
        else:
            xy = self.grid.centres(self.path)
            self._wp = xy
            self._path_xy = [(float(a), float(b)) for a, b in xy]
            seg = [math.hypot(self._path_xy[i + 1][0] - self._path_xy[i][0], self._path_xy[i + 1][1] - self._path_xy[i][1])
                   for i in range(len(xy) - 1)]
            self._seglen = seg
            self._arc = [0.0]
            for s_ in seg:
                self._arc.append(self._arc[-1] + s_)
            self._path_len = self._arc[-1]
        self._s = 0.0
        self._seg = 0
        self._wi = 1 if self.path is not None else 0
        self._proj = self._path_xy[0] if self._path_xy is not None else (gx, gy)

    # --- progress along the path -----------------------------------------------------------------
    def _update_progress(self, x: float, y: float) -> None:
        P = self._path_xy
        if P is None:
            return
        n = len(P)
        if n >= 2:
            best_d, best_s, best_j, best_p = math.inf, 0.0, self._seg, self._proj
            for j in range(self._seg, min(self._seg + 3, n - 1)):
                ax, ay = P[j]
                bx, by = P[j + 1]
                ex, ey = bx - ax, by - ay
                ll = self._seglen[j]
                t = 0.0 if ll == 0 else min(1.0, max(0.0, ((x - ax) * ex + (y - ay) * ey) / (ll * ll)))
                qx, qy = ax + t * ex, ay + t * ey
                d = math.hypot(qx - x, qy - y)
                if d < best_d - 1e-9:
                    best_d, best_s, best_j, best_p = d, self._arc[j] + t * ll, j, (qx, qy)
            if best_s >= self._s:
                self._s, self._seg, self._proj = best_s, best_j, best_p
        tol = self.waypoint_tolerance
        while self._wi < n:
            wx, wy = P[self._wi]
            if self._arc[self._wi] <= self._s + 1e-9 or math.hypot(wx - x, wy - y) <= tol:
                if self._arc[self._wi] > self._s:
                    self._s, self._proj = self._arc[self._wi], (wx, wy)
                    self._seg = min(self._wi, n - 2)
                self._wi += 1
            else:
                break

    def _deviation(self, x: float, y: float) -> float:
        if self._path_xy is None:
            return 0.0
        return math.hypot(self._proj[0] - x, self._proj[1] - y)

    def _potential(self, x: float, y: float) -> float:
        if self._path_xy is None:
            return -math.hypot(self._goal_xy[0] - x, self._goal_xy[1] - y)
        return -((self._path_len - self._s) + math.hypot(self._proj[0] - x, self._proj[1] - y))

    def _clearance(self, x: float, y: float, heading: float) -> float:
        if self.world is not None and self.world.in_contact:
            return 0.0
        g = self.grid
        return float(footprint_clearance(g.occupancy, g.cell_size, x, y, heading, self.spec_agv.length, self.spec_agv.width))

    def _update_turns(self, x: float, y: float) -> None:
        dx, dy = x - self._last_xy[0], y - self._last_xy[1]
        d = math.hypot(dx, dy)
        if d < 1e-4:
            return
        octant = int(round(math.atan2(dy, dx) / (math.pi / 4))) % 8
        if octant == self._stable_oct:
            self._cand_oct, self._cand_dist = None, 0.0
            return
        if octant == self._cand_oct:
            self._cand_dist += d
        else:
            self._cand_oct, self._cand_dist = octant, d
        if self._cand_dist >= 0.3 * self.grid.cell_size:
            if self._stable_oct is not None:
                self._turns += 1
            self._stable_oct, self._cand_oct, self._cand_dist = octant, None, 0.0

    # --- step ------------------------------------------------------------------------------------
    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        """Apply a normalised ``[speed, yaw_rate]`` command for ``frame_skip`` substeps."""
        if self._pending_reset or self.world is None:
            raise RuntimeError("call reset() before step()")
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (2,) or not np.all(np.isfinite(a)):
            raise ValueError(f"action must be 2 finite numbers [speed, yaw_rate] in [-1, 1], got {action!r}")
        s = self.spec_agv
        w = self.world
        w.step(min(1.0, max(-1.0, float(a[0]))) * s.max_speed, min(1.0, max(-1.0, float(a[1]))) * s.max_yaw_rate,
               self.frame_skip)
        self._steps += 1
        x, y, th = w.pose
        self._distance += math.hypot(x - self._last_xy[0], y - self._last_xy[1])
        self._update_turns(x, y)
        self._last_xy = (x, y)
        self._trace.append((x, y))
        self._update_progress(x, y)
        self._dev = self._deviation(x, y)
        self._max_dev = max(self._max_dev, self._dev)
        phi = self._potential(x, y)
        c = self._clearance(x, y, th)
        self._clear_now = c
        self._min_clear = min(self._min_clear, c)
        self._sum_clear += c
        self._n_clear += 1

        rw = self.reward_weights
        new_coll = w.collisions - self._last_collisions
        new_contact = w.contact_time - self._last_contact
        self._last_collisions, self._last_contact = w.collisions, w.contact_time
        reached = math.hypot(self._goal_xy[0] - x, self._goal_xy[1] - y) <= self.goal_tolerance
        reward = (rw["progress"] * (phi - self._phi) + rw["collision"] * new_coll + rw["contact"] * new_contact
                  + rw["time"] * self.step_dt + (rw["goal"] if reached else 0.0))
        self._phi = phi
        self._success = reached
        terminated = reached or (self.terminate_on_collision and new_coll > 0)
        truncated = (not terminated) and w.time >= self.time_limit - 1e-9
        if terminated or truncated:
            self._pending_reset = True
        obs = self._observe(x, y, th)
        if self.render_mode == "human":
            self.render()
        return obs, float(reward), bool(terminated), bool(truncated), self._info(x, y, th)

    # --- observation and info --------------------------------------------------------------------
    def _observe(self, x: float, y: float, heading: float) -> Any:
        g = self.grid
        v, w = self.world.velocity
        obs = np.empty(len(self._obs_low), dtype=np.float32)
        observe_into(obs, g.occupancy, g.cell_size, x, y, heading, v, w, self._angles, self.ray_range, self._goal_arr,
                     self._wp, min(self._wi, len(self._wp) - 1), self.n_waypoints, self.obs_distance_clip,
                     self._obs_low, self._obs_high)
        self._last_obs = obs
        if self.obs_mode == "flat":
            return obs
        sl = self.obs_slices
        return {key: obs[sl[key]].copy() for key in sl}

    def _info(self, x: float, y: float, heading: float) -> dict[str, Any]:
        w = self.world
        v, yr = w.velocity
        return {
            "is_success": self._success,
            "collisions": w.collisions,
            "contact_time_s": w.contact_time,
            "in_contact": w.in_contact,
            "clearance": self._clear_now,
            "min_clearance": self._min_clear,
            "mean_clearance": self._sum_clear / self._n_clear,
            "distance_travelled": self._distance,
            "waypoint_index": self._wi,
            "n_waypoints": len(self.path) if self.path is not None else 0,
            "path_length": self._path_len,
            "path_progress": self._s,
            "path_deviation": self._dev,
            "max_path_deviation": self._max_dev,
            "turns": self._turns,
            "pose": (x, y, heading),
            "velocity": (v, yr),
            "time_s": w.time,
        }

    # --- state for trackers ----------------------------------------------------------------------
    @property
    def path_xy(self) -> np.ndarray:
        """(N, 2) waypoints (cell centres, m) of the current episode; just the goal when goal-only."""
        return self._wp

    @property
    def pose(self) -> tuple[float, float, float]:
        """(x, y, heading) of the AGV in the paper's frame."""
        return self.world.pose

    @property
    def collision_log(self) -> list[tuple[float, float, float]]:
        """(time s, x, y) of the AGV's centre at the start of each collision this episode."""
        return list(self.world.collision_log)

    @property
    def trajectory(self) -> np.ndarray:
        """(T, 2) positions after reset and after each step of the episode so far."""
        return np.asarray(self._trace)

    # --- rendering -------------------------------------------------------------------------------
    def render(self) -> np.ndarray | None:
        """``rgb_array``: an (H*px, W*px, 3) uint8 frame; ``human``: draw it in a matplotlib window."""
        if self.render_mode is None:
            gym.logger.warn("render() called without render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        frame = self._frame()
        if self.render_mode == "rgb_array":
            return frame
        import matplotlib.pyplot as plt

        if self._fig is None:
            plt.ion()
            self._fig, ax = plt.subplots(figsize=(6, 6))
            self._im = ax.imshow(frame)
            ax.set_axis_off()
        else:
            self._im.set_data(frame)
        self._fig.canvas.draw_idle()
        plt.pause(1.0 / self.metadata["render_fps"])
        return None

    def _frame(self) -> np.ndarray:
        g = self.grid
        cv = Canvas(g.occupancy, g.cell_size, self.render_cell_px)
        l = g.cell_size
        cv.square(g.centre(self.start), 0.3 * l, START)
        cv.square(self._goal_xy, 0.3 * l, GOAL)
        if self._path_xy is not None:
            cv.polyline(self._wp, PATH, 1)
            cv.dots(self._wp, PATH, 2)
            i0 = min(self._wi, len(self._wp) - 1)
            cv.dots(self._wp[i0:i0 + self.n_waypoints], NEXT, 3)
        cv.polyline(np.asarray(self._trace), TRACE, 0)
        if self.world is not None:
            x, y, th = self.world.pose
            rays = self._last_obs[self.obs_slices["rays"]].astype(np.float64)
            ends = np.column_stack((x + rays * np.cos(th + self._angles), y + rays * np.sin(th + self._angles)))
            for e in ends:
                cv.polyline(np.array([(x, y), e]), RAY, 0)
            cv.polygon(footprint_corners(x, y, th, self.spec_agv.length, self.spec_agv.width), AGV)
            f = footprint_corners(x + 0.4 * self.spec_agv.length * math.cos(th), y + 0.4 * self.spec_agv.length * math.sin(th),
                                  th, 0.2 * self.spec_agv.length, 0.8 * self.spec_agv.width)
            cv.polygon(f, AGV_FRONT)
        return cv.img

    def close(self) -> None:
        """Close the matplotlib window of the human render mode, if open."""
        if self._fig is not None:
            import matplotlib.pyplot as plt

            plt.close(self._fig)
            self._fig = None

    # --- pickling --------------------------------------------------------------------------------
    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_fig"] = None
        state.pop("_im", None)
        return state
