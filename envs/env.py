"""AGVGridEnv: a pymunk rigid-body AGV that drives on the grid world and tracks a planner's waypoints.

The env wires the parts together: its arguments (:mod:`envs.config`), the physics world
(:mod:`envs.physics`), progress along the path (:mod:`envs.progress`), the sensors
(:mod:`envs.sensors`) and the drawing (:mod:`envs.render`).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from agv_aco.core.grid import Cell, GridMap
from agv_aco.core.metrics import path_problems
from agv_aco.maps.generate import random_map
from agv_aco.maps.tasks import check_task, corners_or_nearest, random_partner, random_task
from agv_aco.planners import plan, planner_info
from envs.config import (
    FOOTPRINT_WAYPOINT_TOLERANCE,
    RENDER_MODES,
    RESET_OPTIONS,
    CellPath,
    EnvConfig,
    MapSource,
    Randomization,
    RandomMapSpec,
    TaskCell,
    TaskPair,
    check_start_noise,
    check_tunnelling,
)
from envs.dynamic import DynamicObstacles
from envs.physics import AGVSpec, World
from envs.progress import PathProgress
from envs.render import SceneRenderer, has_display
from envs.sensors import NO_OBSTACLES, footprint_clearance, observe_into, obstacle_clearance

#: clearance (m) the footprint must keep from obstacles at a start pose drawn with init_noise
_NOISE_CLEARANCE = 0.02
#: the reward terms of info["rewards"], in the order they are summed
REWARD_TERMS = ("progress", "collision", "contact", "time", "goal")
_TIME_KEYS = ("time_limit", "physics_dt", "frame_skip")


def episode_steps(time_limit: float, step_dt: float) -> int:
    """Env steps until ``time_limit`` truncates an episode of ``step_dt`` second steps (what ``max_episode_steps`` is)."""
    return max(1, math.ceil(time_limit / step_dt - 1e-6))


class AGVGridEnv(gym.Env):
    """A differential-drive AGV with a rigid rectangular footprint tracking a planned path on a grid map.

    ## Description

    The world is the planning core's grid map (:class:`agv_aco.core.grid.GridMap`): blocked cells are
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
                (they stop at cell squares, walls and moving obstacles)
    obstacles   only with ``obs_obstacles = K > 0``: the K nearest moving obstacles' position (m, body
                frame, clipped to ``obs_distance_clip``) and velocity (m/s, body frame), 4 values each,
                nearest first; missing obstacles read ``(obs_distance_clip, 0, 0, 0)``
    ==========  =====================================================================================

    ``obs_mode="dict"``: a ``Dict`` with those five keys (``waypoints`` flat, (x0, y0, x1, y1, ...)). Without
    waypoints (``planner=None``) every waypoint is the goal. ``env.unwrapped.obs_slices`` gives the
    flat layout.

    ``obs_mode="goal"`` (goal-conditioned, for hindsight experience replay): a ``Dict`` with
    ``observation`` (velocity, heading, rays: nothing that names the goal), ``achieved_goal`` (the
    AGV's centre ``(x, y)``, m) and ``desired_goal`` (the goal cell's centre), both within the map;
    the step reward is then ``compute_reward(achieved_goal, desired_goal, info)``: 0 within
    ``goal_tolerance``, else -1 (vectorised over leading axes).

    ## Rewards

    Per step, with the weights of ``reward_weights`` (defaults in ``DEFAULT_REWARD_WEIGHTS``)::

        progress * (phi(s') - phi(s))     potential-based, phi = -(path length still to go from the
                                          AGV's projection on the path + its distance to that point);
                                          goal-only: phi = -distance to the goal
      + collision * new collisions        a collision is the start of a period of contact
      + contact * seconds in contact
      + time * step seconds               time cost
      + goal                              once, when the goal is reached

    ``info["rewards"]`` holds the five weighted terms (their sum is the reward, except with
    ``obs_mode="goal"``, whose reward is the sparse goal reward). ``info["cost"]`` is the safe-RL
    cost of the step: 1 per new collision plus the seconds spent in contact (0 without contact).

    ## Starting State

    The AGV rests at the start cell's centre facing the first waypoint after the start (or the goal),
    plus uniform noise of ``init_noise = (position m, heading rad)`` drawn from ``self.np_random``
    (redrawn until the footprint is clear). Random maps are drawn from ``self.np_random`` too.

    The task: ``start`` and ``goal`` are cells, ``"corners"`` (the default: the corner cells when both
    are free and connected, else the free cells nearest the corners in the largest region) or
    ``"random"`` (free, connected, at least ``random_task_fraction`` of the diagonal apart, from
    ``self.np_random``); or ``scenarios`` (a MovingAI ``.scen`` file or a list of (start, goal)
    pairs) gives one task per episode, cycled (from the first after a seeded reset) or sampled.
    ``randomize`` (or ``reset(options={"randomize": ...})``) draws the footprint scale, the mass and
    the traction per episode from ``self.np_random`` and may replace ``init_noise``.

    ## Episode End

    ``terminated`` when the centre is within ``goal_tolerance`` of the goal cell's centre
    (``info["is_success"]``) or, with ``terminate_on_collision``, at the first collision.
    ``truncated`` when ``time_limit`` simulated seconds have passed (``episode_steps`` steps; the
    registered ids set ``max_episode_steps`` to the same number).

    ## Info

    ``is_success``, ``collisions`` (count), ``contact_time_s``, ``in_contact``, ``clearance`` (m,
    footprint to the nearest obstacle square or wall, now), ``min_clearance`` and ``mean_clearance``
    (over the episode's steps), ``distance_travelled`` (m), ``waypoint_index`` (waypoints passed,
    i.e. the index of the next one; the start counts as passed), ``n_waypoints``, ``path_length`` (m),
    ``path_progress`` (m along the path), ``path_deviation`` and ``max_path_deviation`` (m from the
    AGV's centre to its projection on the path, now and over the episode; 0 goal-only), ``turns``
    (direction changes of the driven trajectory, counted on its 8-way quantised direction of travel
    like the plan's turns), ``pose`` ``(x, y, heading)`` in the paper's frame, ``velocity``
    ``(speed, yaw_rate)``, ``time_s``, ``cost`` (the step's safe-RL cost) and ``rewards`` (the
    weighted reward terms of the step; zeros after reset). Collisions with moving obstacles count in
    ``collisions`` too; ``static_collisions`` and ``dynamic_collisions`` split them (periods of contact
    with cells and walls, with moving obstacles) and ``min_dynamic_clearance`` is the least footprint
    distance to a moving obstacle over the episode (inf without any).

    ## Moving obstacles

    ``dynamic_obstacles`` (an int N or a dict, :mod:`envs.dynamic`): people (0.25 m discs) and AGVs
    (0.6 x 0.4 m rectangles) walking A* routes between free cells (``wander``, ``crossing`` the AGV's
    path, ``patrol``) as kinematic pymunk bodies, spawned clear of the AGV's start, never overlapping
    walls or each other, all motion from ``np_random``. ``obstacle_positions()`` and
    ``obstacle_velocities()`` give their (N, 2) state. The default 0 leaves every episode as it was.

    ## Arguments

    :class:`envs.config.EnvConfig` holds every argument with its default and rule (``default_config()``
    as a dict); a bad argument is a ``ValueError`` naming it. ``map`` (a ``GridMap``, a map
    file path, or random-map settings ``{"size": 20 or (h, w), "density": 0.2, "cell_size": 1.0}``
    drawn at each reset), ``start``/``goal`` (cells, ``"corners"`` or ``"random"``), ``scenarios``,
    ``scenario_order``, ``random_task_fraction``, ``waypoints`` or ``planner`` and
    ``planner_options``, ``footprint``, ``mass``, drive limits, ``n_rays``, ``ray_range``,
    ``n_waypoints``, ``physics_dt``, ``frame_skip``, ``time_limit``, ``terminate_on_collision``,
    tolerances, ``reward_weights``, ``obs_mode``, ``init_noise``, ``randomize``, ``render_mode``
    ("rgb_array" or "human"; human warns when there is no display) and ``render_cell_px``.
    ``reset(options=...)`` takes ``map``, ``start``, ``goal``, ``task`` (a (start, goal) pair, or
    ``"corners"``/``"random"``), ``waypoints`` and ``randomize`` for one episode (a ``map`` without
    ``waypoints`` drops the configured waypoints: the planner plans on it), checked by the same
    rules; a task from the options or the scenarios whose cells are not connected is a ValueError
    naming them. Waypoints must be free cells, each an 8-neighbour of the one before (``raw_waypoints=True``
    takes any free cells, e.g. a sparse route). The footprint must be clear of obstacles at the start pose.

    ## Version History

    * v0: initial version; later additions keep every v0 default episode unchanged: task words and
      scenarios, ``info["cost"]`` and ``info["rewards"]``, ``obs_mode="goal"``, ``randomize``,
      ``dynamic_obstacles`` and ``obs_obstacles`` (moving obstacles; the info keys ``static_collisions``,
      ``dynamic_collisions``, ``dynamic_clearance``, ``min_dynamic_clearance``), ``replace_path``.
    """

    #: ``render_fps`` of the class is the default step's; each instance sets its own, ``1 / (physics_dt * frame_skip)``
    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 10}

    def __init__(self, **kwargs: Any):
        cfg = EnvConfig.from_kwargs(kwargs)
        self.config = cfg
        length, width = cfg.footprint
        self.spec_agv = AGVSpec(length=length, width=width, mass=cfg.mass, max_speed=cfg.max_speed,
                                max_yaw_rate=cfg.max_yaw_rate, max_accel=cfg.max_accel,
                                max_yaw_accel=cfg.max_yaw_accel, traction=cfg.traction)
        self.n_rays, self.ray_range, self.n_waypoints = cfg.n_rays, cfg.ray_range, cfg.n_waypoints
        self._base_spec = self.spec_agv
        self.physics_dt, self.frame_skip = cfg.physics_dt, cfg.frame_skip
        self.step_dt = self.physics_dt * self.frame_skip
        self.metadata = {**type(self).metadata, "render_fps": 1.0 / self.step_dt}
        self.max_episode_steps = episode_steps(cfg.time_limit, self.step_dt)
        self.time_limit, self.terminate_on_collision = cfg.time_limit, cfg.terminate_on_collision
        self.goal_tolerance, self.waypoint_tolerance = cfg.goal_tolerance, cfg.waypoint_tolerance
        self.obs_distance_clip, self.init_noise = cfg.obs_distance_clip, cfg.init_noise
        self.reward_weights = dict(cfg.reward_weights)
        self.obs_mode, self.planner, self.planner_options = cfg.obs_mode, cfg.planner, dict(cfg.planner_options)
        if self.planner is not None and self.planner_options.get("footprint") is not None:
            # a footprint-aware plan is safe at the cell centres where it turns: pass its waypoints close to them
            self.waypoint_tolerance = min(self.waypoint_tolerance, FOOTPRINT_WAYPOINT_TOLERANCE)
        self.render_mode, self.render_cell_px = cfg.render_mode, cfg.render_cell_px
        self.randomize = dict(cfg.randomize)
        self.random_task_fraction = cfg.random_task_fraction
        self.dynamic_spec, self.obs_obstacles = cfg.dynamic_obstacles, cfg.obs_obstacles
        self._dyn: DynamicObstacles | None = None
        self._obst = NO_OBSTACLES
        if self.render_mode == "human" and not has_display():
            gym.logger.warn("render_mode='human' but no display was found (DISPLAY and WAYLAND_DISPLAY are unset): "
                            "frames are drawn but no window can open; use render_mode='rgb_array' to get the frames")

        self._map_source: GridMap | RandomMapSpec = cfg.map
        self._start_cfg, self._goal_cfg = cfg.start, cfg.goal
        self._waypoints_cfg = list(cfg.waypoints) if cfg.waypoints is not None else None
        self._scenarios = cfg.scenarios.tasks if cfg.scenarios is not None else None
        self._scenario_order, self._scenario_next = cfg.scenario_order, 0
        self._corner_cache: dict = {}
        if cfg.scenarios is not None:
            self._check_scenarios(cfg.scenarios)
        if isinstance(self._map_source, GridMap):  # check fixed-map arguments now, naming the argument
            self.grid: GridMap = self._map_source
            self._resolve_task(self.grid, self._start_cfg, self._goal_cfg, self._waypoints_cfg, np.random.default_rng(0))
        else:  # a placeholder until reset draws the first map
            self.grid = self._draw_random_map(self._map_source, np.random.default_rng(0), None, None)

        self._angles = np.linspace(0.0, 2.0 * math.pi, self.n_rays, endpoint=False)
        self._build_spaces()
        self._plan_cache: dict = {}
        self.world: World | None = None
        self._fig = None
        self._scene: SceneRenderer | None = None
        self._pending_reset = True
        self._time_limit_checked = False

    # --- the task ----------------------------------------------------------------------------------
    @staticmethod
    def _norm_cell(grid: GridMap, cell: Cell) -> Cell:
        r, c = cell
        return (r + grid.height if r < 0 else r, c + grid.width if c < 0 else c)

    def _check_scenarios(self, scen) -> None:
        """Scenario cells on the map (fixed map) and the map size a .scen file names."""
        src = self._map_source
        shape = src.shape if isinstance(src, GridMap) else tuple(src.size)
        if scen.shape is not None and tuple(scen.shape) != tuple(shape):
            raise ValueError(f"scenarios {scen.source} are for a {scen.shape[0]}x{scen.shape[1]} map (rows x cols), "
                             f"the env's map is {shape[0]}x{shape[1]}")
        if isinstance(src, GridMap):
            for i, (s_, g_) in enumerate(scen.tasks):
                src.check_cell(self._norm_cell(src, s_), f"scenarios[{i}] start")
                src.check_cell(self._norm_cell(src, g_), f"scenarios[{i}] goal")

    def _corners(self, grid: GridMap) -> tuple[Cell, Cell]:
        key = (grid.shape, grid.occupancy.tobytes())
        task = self._corner_cache.get(key)
        if task is None:
            if len(self._corner_cache) > 64:
                self._corner_cache.clear()
            task = self._corner_cache[key] = corners_or_nearest(grid)
        return task

    def _resolve_task(self, grid: GridMap, start: Cell | str | None, goal: Cell | str | None,
                      waypoints: list[Cell] | None, rng: np.random.Generator) -> tuple[Cell, Cell, list[Cell] | None]:
        if waypoints is not None:
            if "random" in (start, goal):
                raise ValueError("a 'random' start or goal cannot be combined with waypoints (they fix the task)")
            for i, cell in enumerate(waypoints):
                grid.check_cell(self._norm_cell(grid, cell), f"waypoints[{i}]")
            waypoints = [self._norm_cell(grid, c) for c in waypoints]
            if not self.config.raw_waypoints:
                problems = path_problems(grid, waypoints, corner_cutting=True)
                if problems:
                    raise ValueError(f"waypoints must be a path of neighbouring free cells (or pass raw_waypoints=True): "
                                     f"{problems[0]}")
            start = waypoints[0] if start in (None, "corners") else start
            goal = waypoints[-1] if goal in (None, "corners") else goal
        if start in (None, "corners") or goal in (None, "corners"):
            c_start, c_goal = self._corners(grid)
            start = c_start if start in (None, "corners") else start
            goal = c_goal if goal in (None, "corners") else goal
        frac = self.random_task_fraction
        if start == "random" and goal == "random":
            start, goal = random_task(grid, rng, frac)
        elif start == "random":
            goal = grid.check_cell(self._norm_cell(grid, goal), "goal")
            start = random_partner(grid, goal, rng, frac)
        elif goal == "random":
            start = grid.check_cell(self._norm_cell(grid, start), "start")
            goal = random_partner(grid, start, rng, frac)
        start = grid.check_cell(self._norm_cell(grid, start), "start")
        goal = grid.check_cell(self._norm_cell(grid, goal), "goal")
        if waypoints is not None and (waypoints[0] != start or waypoints[-1] != goal):
            raise ValueError(f"waypoints must run from start {start} to goal {goal}, got {waypoints[0]} .. {waypoints[-1]}")
        return start, goal, waypoints

    @staticmethod
    def _draw_random_map(src: RandomMapSpec, rng: np.random.Generator, start: Cell | None, goal: Cell | None) -> GridMap:
        h, w = src.size
        s = (0, 0) if start is None else start
        g = (h - 1, w - 1) if goal is None else goal
        return random_map(h, w, src.density, seed=rng, start=s, goal=g, cell_size=src.cell_size)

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
        if self.obs_obstacles:
            vmax = 2.0 * self.dynamic_spec.max_speed + 1e-6
            one_lo, one_hi = np.array([-dc, -dc, -vmax, -vmax]), np.array([dc, dc, vmax, vmax])
            parts["obstacles"] = (np.tile(one_lo, self.obs_obstacles), np.tile(one_hi, self.obs_obstacles))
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
        elif self.obs_mode == "goal":
            sl = self.obs_slices
            self._goal_obs_index = np.r_[sl["velocity"], sl["heading"], sl["rays"],
                                         sl.get("obstacles", slice(0, 0))]
            src = self._map_source
            (h, w), l = (src.shape, src.cell_size) if isinstance(src, GridMap) else (src.size, src.cell_size)
            self._goal_low = np.zeros(2, dtype=np.float32)
            self._goal_high = np.array([w * l, h * l], dtype=np.float32)
            pos = spaces.Box(self._goal_low, self._goal_high, dtype=np.float32)
            self.observation_space = spaces.Dict({
                "observation": spaces.Box(low[self._goal_obs_index], high[self._goal_obs_index], dtype=np.float32),
                "achieved_goal": pos,
                "desired_goal": spaces.Box(self._goal_low, self._goal_high, dtype=np.float32),
            })
        else:
            self.observation_space = spaces.Dict({
                key: spaces.Box(lo.astype(np.float32), hi.astype(np.float32), dtype=np.float32)
                for key, (lo, hi) in parts.items()
            })

    # --- reset -----------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        """Start an episode; ``options`` may hold ``map``, ``start``, ``goal``, ``task``, ``waypoints`` and ``randomize``."""
        super().reset(seed=seed)
        if not self._time_limit_checked:
            self._time_limit_checked = True
            self._warn_outer_time_limit()
        if options is not None and not isinstance(options, dict):
            raise ValueError(f"reset options must be a dict with keys among {', '.join(RESET_OPTIONS)}, got {options!r}")
        options = dict(options or {})
        bad = sorted(str(k) for k in set(options) - set(RESET_OPTIONS))
        if bad:
            raise ValueError(f"reset options take keys {', '.join(RESET_OPTIONS)}; got unknown {bad}")
        if seed is not None:
            self._scenario_next = 0
        what = None  # where a task to check for connectivity came from
        if "task" in options:
            if "start" in options or "goal" in options:
                raise ValueError("reset options: give either 'task' or 'start'/'goal', not both")
            start_arg, goal_arg = TaskPair().check("options['task']", options["task"])
            what = "reset options['task']"
        else:
            start_arg = TaskCell().check("options['start']", options["start"]) if "start" in options else self._start_cfg
            goal_arg = TaskCell().check("options['goal']", options["goal"]) if "goal" in options else self._goal_cfg
            if "start" in options or "goal" in options:
                what = "reset options start/goal"
        if "waypoints" in options:
            wp = CellPath().check("options['waypoints']", options["waypoints"])
            wp_arg = list(wp) if wp is not None else None
        else:  # a new map without new waypoints: plan (or go goal-only) rather than reuse the configured path
            wp_arg = None if "map" in options else self._waypoints_cfg
        if self._scenarios is not None and what is None and wp_arg is None:
            n = len(self._scenarios)
            if self._scenario_order == "sample":
                k = int(self.np_random.integers(n))
            else:
                k, self._scenario_next = self._scenario_next % n, self._scenario_next + 1
            start_arg, goal_arg = self._scenarios[k]
            what = f"scenarios[{k}]"
        src = MapSource().check("options['map']", options["map"]) if "map" in options else self._map_source
        if isinstance(src, GridMap):
            grid = src
        else:
            h, w = src.size
            s = self._norm_cell(GridMap(np.zeros((h, w), bool)), start_arg) if isinstance(start_arg, tuple) else None
            g = self._norm_cell(GridMap(np.zeros((h, w), bool)), goal_arg) if isinstance(goal_arg, tuple) else None
            if wp_arg is not None:
                s, g = s or wp_arg[0], g or wp_arg[-1]
            grid = self._draw_random_map(src, self.np_random, s, g)
        start, goal, path = self._resolve_task(grid, start_arg, goal_arg, wp_arg, self.np_random)
        if what is not None and path is None:
            check_task(grid, start, goal, what)
        if path is None and self.planner is not None:
            path = self._plan(grid, start, goal)
        self.grid, self.start, self.goal = grid, start, goal
        self.path: list[Cell] | None = path
        gx, gy = grid.centre(goal)
        self._goal_xy, self._goal_arr = (gx, gy), np.array([gx, gy])
        self._wp = grid.centres(path) if path is not None else np.array([[gx, gy]])
        self._progress = PathProgress(self._wp if path is not None else None, (gx, gy), self.waypoint_tolerance)
        self._progress_offset = 0.0
        self._wp_lead = 0  # 1 after replace_path put the AGV's position before the new path's cells
        noise = self._randomize_episode(options)

        sx, sy = grid.centre(start)
        target = tuple(self._wp[1]) if path is not None and len(path) > 1 else (gx, gy)
        heading = math.atan2(target[1] - sy, target[0] - sx) if (target[0], target[1]) != (sx, sy) else 0.0
        x, y = sx, sy
        pn, hn = noise
        if pn > 0 or hn > 0:
            for _ in range(100):
                x = sx + float(self.np_random.uniform(-pn, pn))
                y = sy + float(self.np_random.uniform(-pn, pn))
                th = heading + float(self.np_random.uniform(-hn, hn))
                if footprint_clearance(grid.occupancy, grid.cell_size, x, y, th, self.spec_agv.length,
                                       self.spec_agv.width) > _NOISE_CLEARANCE:
                    heading = th
                    break
            else:
                x, y = sx, sy
        if footprint_clearance(grid.occupancy, grid.cell_size, x, y, heading, self.spec_agv.length,
                               self.spec_agv.width) <= 0.0:
            raise ValueError(f"the {self.spec_agv.length:g} m x {self.spec_agv.width:g} m footprint does not fit at the start "
                             f"cell {start} of {grid.name or grid!r}: it touches an obstacle or the map edge")
        if self.world is None:
            self.world = World(grid, self.spec_agv, self.physics_dt, (x, y, heading))
        else:
            self.world.spec = self.spec_agv
            self.world.build(grid, (x, y, heading))
        self._dyn, self._obst = None, NO_OBSTACLES
        if self.dynamic_spec.count:  # draws from np_random only when there are moving obstacles
            self._dyn = DynamicObstacles(self.dynamic_spec)
            rng = np.random.default_rng(int(self.np_random.integers(2**63 - 1)))
            shapes, poses = self._dyn.reset(grid, rng, (x, y), path)
            self.world.add_obstacles(shapes, poses)
            self._obst = self._dyn.obstacles
        self._scene = None  # the static layer of the frames is drawn again for this episode
        self._last_cost = 0.0
        self._last_terms = dict.fromkeys(REWARD_TERMS, 0.0)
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
        self._progress.update(x, y)
        self._dev = self._max_dev = self._progress.deviation(x, y)
        self._phi = self._progress.potential(x, y)
        c = self._clearance(x, y, heading)
        self._min_clear, self._sum_clear, self._n_clear = c, c, 1
        self._clear_now = c
        self._dyn_clear = self._min_dyn_clear = self._dynamic_clearance(x, y, heading)
        self._pending_reset = False
        obs = self._observe(x, y, heading)
        if self.render_mode == "human":
            self.render()
        return obs, self._info(x, y, heading)

    def _randomize_episode(self, options: dict[str, Any]) -> tuple[float, float]:
        """Draw this episode's AGV (footprint scale, mass, traction) from ``np_random``; return the start noise."""
        if "randomize" in options:
            rz = Randomization().check("options['randomize']", options["randomize"])
            if "footprint" in rz:
                c = self.config
                for k in rz["footprint"]:
                    check_tunnelling((c.footprint[0] * k, c.footprint[1] * k), c.max_speed, c.max_yaw_rate,
                                     self.physics_dt, " (with the footprint scaled by options['randomize'])")
            if "start_noise" in rz:
                check_start_noise("options['randomize']['start_noise']", rz["start_noise"], self.grid.cell_size)
        else:
            rz = self.randomize
        spec = self._base_spec
        if rz:
            changes: dict[str, float] = {}
            if "footprint" in rz:
                k = float(self.np_random.uniform(*rz["footprint"]))
                changes.update(length=spec.length * k, width=spec.width * k)
            for key in ("mass", "traction"):
                if key in rz:
                    changes[key] = float(self.np_random.uniform(*rz[key]))
            spec = dataclasses.replace(spec, **changes)
        self.spec_agv = spec
        return rz.get("start_noise", self.init_noise)

    def _warn_outer_time_limit(self) -> None:
        """Warn once when gym.make's registered TimeLimit would end episodes before this env's own time_limit."""
        spec = self.spec
        if spec is None or not any(k in (spec.kwargs or {}) for k in _TIME_KEYS):
            return
        registered = gym.registry.get(spec.id)
        limit = getattr(registered, "max_episode_steps", None)
        if limit is not None and limit < self.max_episode_steps:
            gym.logger.warn(
                f"{spec.id} is registered with max_episode_steps={limit}, but this env's time_limit of "
                f"{self.time_limit:g} s takes {self.max_episode_steps} steps: gym.make's TimeLimit truncates first "
                f"unless you passed max_episode_steps to gym.make; pass max_episode_steps={self.max_episode_steps} "
                "(or -1 for none) to match")

    def _dynamic_clearance(self, x: float, y: float, heading: float) -> float:
        if self._dyn is None:
            return math.inf
        if self.world is not None and self.world.in_dynamic_contact:
            return 0.0
        return float(obstacle_clearance(x, y, heading, self.spec_agv.length, self.spec_agv.width, self._obst))

    def _clearance(self, x: float, y: float, heading: float) -> float:
        if self.world is not None and self.world.in_static_contact:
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
        dyn = self._dyn
        if dyn is not None:
            px, py, _ = w.pose
            dyn.step(self.step_dt, (px, py), 0.5 * math.hypot(s.length, s.width))
            w.set_obstacle_motion(None, dyn.velocities, dyn.yaw_rates)  # pymunk moves them to where dyn.step decided
        w.step(min(1.0, max(-1.0, float(a[0]))) * s.max_speed, min(1.0, max(-1.0, float(a[1]))) * s.max_yaw_rate,
               self.frame_skip)
        if dyn is not None:
            dyn.commit()
            self._obst = dyn.obstacles
        x, y, th = w.pose
        self._distance += math.hypot(x - self._last_xy[0], y - self._last_xy[1])
        self._update_turns(x, y)
        self._last_xy = (x, y)
        self._trace.append((x, y))
        self._progress.update(x, y)
        self._dev = self._progress.deviation(x, y)
        self._max_dev = max(self._max_dev, self._dev)
        phi = self._progress.potential(x, y)
        c = self._clearance(x, y, th)
        self._clear_now = c
        self._min_clear = min(self._min_clear, c)
        self._sum_clear += c
        self._n_clear += 1
        if dyn is not None:
            self._dyn_clear = self._dynamic_clearance(x, y, th)
            self._min_dyn_clear = min(self._min_dyn_clear, self._dyn_clear)

        rw = self.reward_weights
        new_coll = w.collisions - self._last_collisions
        new_contact = w.contact_time - self._last_contact
        self._last_collisions, self._last_contact = w.collisions, w.contact_time
        reached = math.hypot(self._goal_xy[0] - x, self._goal_xy[1] - y) <= self.goal_tolerance
        terms = {"progress": rw["progress"] * (phi - self._phi), "collision": rw["collision"] * new_coll,
                 "contact": rw["contact"] * new_contact, "time": rw["time"] * self.step_dt,
                 "goal": rw["goal"] if reached else 0.0}
        reward = terms["progress"] + terms["collision"] + terms["contact"] + terms["time"] + terms["goal"]
        self._last_terms = terms
        self._last_cost = float(new_coll) + float(new_contact)
        self._phi = phi
        self._success = reached
        terminated = reached or (self.terminate_on_collision and new_coll > 0)
        truncated = (not terminated) and w.time >= self.time_limit - 1e-9
        if terminated or truncated:
            self._pending_reset = True
        obs = self._observe(x, y, th)
        info = self._info(x, y, th)
        if self.obs_mode == "goal":
            reward = float(self.compute_reward(obs["achieved_goal"], obs["desired_goal"], info))
        if self.render_mode == "human":
            self.render()
        return obs, float(reward), bool(terminated), bool(truncated), info

    @property
    def compute_reward(self) -> Any:
        """``compute_reward(achieved_goal, desired_goal, info)`` of ``obs_mode="goal"`` (no such attribute otherwise).

        0 within ``goal_tolerance`` of the goal, else -1. Vectorised: ``achieved_goal`` and
        ``desired_goal`` of shape (..., 2) give rewards of shape (...) (SB3's ``HerReplayBuffer``
        relabels with it); ``info`` is not used. Other modes have no ``compute_reward`` at all, so
        checkers do not take them for goal-conditioned envs.
        """
        if self.obs_mode != "goal":
            raise AttributeError("compute_reward exists only with obs_mode='goal'")
        return self._goal_reward

    def _goal_reward(self, achieved_goal: Any, desired_goal: Any, info: Any) -> np.ndarray | float:
        d = np.linalg.norm(np.asarray(achieved_goal, dtype=np.float64) - np.asarray(desired_goal, dtype=np.float64),
                           axis=-1)
        r = -(d > self.goal_tolerance).astype(np.float64)
        return float(r) if r.ndim == 0 else r

    # --- observation and info --------------------------------------------------------------------
    def _observe(self, x: float, y: float, heading: float) -> Any:
        g = self.grid
        v, w = self.world.velocity
        obs = np.empty(len(self._obs_low), dtype=np.float32)
        observe_into(obs, g.occupancy, g.cell_size, x, y, heading, v, w, self._angles, self.ray_range, self._goal_arr,
                     self._wp, min(self._progress.index, len(self._wp) - 1), self.n_waypoints, self.obs_distance_clip,
                     self._obs_low, self._obs_high, self._obst)
        if self.obs_obstacles:
            sl = self.obs_slices["obstacles"]
            near = (self._dyn.nearest(x, y, heading, self.obs_obstacles, self.obs_distance_clip) if self._dyn is not None
                    else DynamicObstacles.empty_view(self.obs_obstacles, self.obs_distance_clip))
            obs[sl] = np.clip(near.ravel(), self._obs_low[sl], self._obs_high[sl])
        self._last_obs = obs
        if self.obs_mode == "flat":
            return obs
        if self.obs_mode == "goal":
            lo, hi = self._goal_low, self._goal_high
            return {"observation": obs[self._goal_obs_index],
                    "achieved_goal": np.clip(np.array([x, y], dtype=np.float32), lo, hi),
                    "desired_goal": np.clip(self._goal_arr.astype(np.float32), lo, hi)}
        sl = self.obs_slices
        return {key: obs[sl[key]].copy() for key in sl}

    def _info(self, x: float, y: float, heading: float) -> dict[str, Any]:
        w = self.world
        v, yr = w.velocity
        return {
            "is_success": self._success,
            "collisions": w.collisions,
            "static_collisions": w.static_collisions,
            "dynamic_collisions": w.dynamic_collisions,
            "dynamic_clearance": self._dyn_clear,
            "min_dynamic_clearance": self._min_dyn_clear,
            "contact_time_s": w.contact_time,
            "in_contact": w.in_contact,
            "clearance": self._clear_now,
            "min_clearance": self._min_clear,
            "mean_clearance": self._sum_clear / self._n_clear,
            "distance_travelled": self._distance,
            "waypoint_index": self._progress.index,
            "n_waypoints": len(self.path) if self.path is not None else 0,
            "path_length": self._progress_offset + self._progress.length,
            "path_progress": self._progress_offset + self._progress.s,
            "path_deviation": self._dev,
            "max_path_deviation": self._max_dev,
            "turns": self._turns,
            "pose": (x, y, heading),
            "velocity": (v, yr),
            "time_s": w.time,
            "cost": self._last_cost,
            "rewards": dict(self._last_terms),
        }

    # --- state for trackers ----------------------------------------------------------------------
    @property
    def path_xy(self) -> np.ndarray:
        """(N, 2) waypoints (cell centres, m) of the current episode; just the goal when goal-only."""
        return self._wp

    @property
    def waypoint_index(self) -> int:
        """Index into :attr:`path_xy` of the next waypoint (the start counts as passed)."""
        return self._progress.index

    @property
    def pose(self) -> tuple[float, float, float]:
        """(x, y, heading) of the AGV in the paper's frame."""
        return self.world.pose

    def replace_path(self, cells: list[Cell]) -> None:
        """Drive a new path from here on (a local or global replan): ``cells`` from near the AGV to the goal.

        ``info["path_progress"]`` stays continuous (the metres reached on the old path plus those on the new
        one), the reward's potential restarts on the new path without a jump, and ``info["path_length"]``
        becomes the metres reached so far plus the new path's length.
        """
        if self._pending_reset or self.world is None:
            raise RuntimeError("call reset() before replace_path()")
        cells = [self._norm_cell(self.grid, tuple(int(v) for v in c)) for c in cells]
        if not cells or cells[-1] != self.goal:
            raise ValueError(f"a new path must end at the goal {self.goal}, got {cells[-1:] or 'nothing'}")
        for i, c in enumerate(cells):
            self.grid.check_cell(c, f"path[{i}]")
        x, y, _ = self.world.pose
        self._progress_offset += self._progress.s
        self.path = list(cells)
        wp = self.grid.centres(cells)
        if len(wp) == 1 or math.hypot(wp[0, 0] - x, wp[0, 1] - y) > 1e-9:
            wp = np.vstack(([x, y], wp))  # the polyline starts at the AGV, so progress and deviation mean the same
        self._wp_lead = len(wp) - len(cells)
        self._wp = wp
        self._progress = PathProgress(wp, self._goal_xy, self.waypoint_tolerance)
        self._progress.update(x, y)
        self._phi = self._progress.potential(x, y)
        self._scene = None

    @property
    def path_index(self) -> int:
        """Index into :attr:`path` (cells) of the next cell to reach (what :attr:`waypoint_index` is for the cells)."""
        return max(0, self._progress.index - self._wp_lead)

    @property
    def progress_m(self) -> float:
        """Metres reached along the path (continuous over :meth:`replace_path`); what ``info["path_progress"]`` is."""
        return self._progress_offset + self._progress.s

    def obstacle_positions(self) -> np.ndarray:
        """(N, 2) centres (m, paper's frame) of the moving obstacles now; (0, 2) without any."""
        return self._obst[:, :2].copy()

    def obstacle_velocities(self) -> np.ndarray:
        """(N, 2) velocities (m/s) of the moving obstacles over the last step; (0, 2) without any."""
        return self._dyn.velocities.copy() if self._dyn is not None else np.zeros((0, 2))

    @property
    def obstacles(self) -> np.ndarray:
        """(N, 7) moving obstacles as the sensors see them: x, y, kind (0 disc, 1 rect), a, b, cos, sin."""
        return self._obst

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
        if self.world is None:  # before the first reset: the map alone
            sc = SceneRenderer(self.grid, None, None, None, self.render_cell_px)
            return sc.frame(0, self.n_waypoints, None, None, self._angles, (self.spec_agv.length, self.spec_agv.width))
        if self._scene is None:  # once per episode: cells, start, goal and the path
            self._scene = SceneRenderer(self.grid, self.start, self._goal_xy, self._wp if self.path is not None else None,
                                        self.render_cell_px)
        self._scene.extend_trace(self._trace)
        rays = self._last_obs[self.obs_slices["rays"]].astype(np.float64)
        return self._scene.frame(self._progress.index, self.n_waypoints, self.world.pose, rays, self._angles,
                                 (self.spec_agv.length, self.spec_agv.width), obstacles=self._obst)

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
        state["_scene"] = None
        state.pop("_im", None)
        return state
