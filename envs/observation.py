"""The observation, built from sensor parts: one list gives the space, the fill order, the slices and the goal-mode view.

A :class:`SensorPart` is one named run of the flat observation vector: its bounds (from the env's
:class:`envs.config.EnvConfig`), the function that fills it from a :class:`Snapshot` (what the
vehicle senses at one moment), whether ``obs_mode="goal"``'s ``observation`` keeps it, and the
config fields that fix its size and scale (:func:`layout_keys`, which a trained policy pins).
:data:`PARTS` lists them in vector order; :class:`ObservationLayout` turns the list into the flat
``Box``, the ``Dict`` of the dict mode, ``obs_slices`` and the goal mode's index, and fills a vector
part by part before clipping it to the bounds.

A new sensor is one part here and its kernel in :mod:`envs.sensors` (numba, the paper's frame).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium import spaces

from envs.config import EnvConfig
from envs.dynamic import DynamicObstacles
from envs.sensors import body_points_into, cast_rays_obstacles_into, clip_into


class Snapshot:
    """What the sensor parts read at one moment: the map, the vehicle's pose, motion and rays, the task, the obstacles."""

    __slots__ = ("occupancy", "cell_size", "x", "y", "heading", "speed", "yaw_rate", "angles", "ray_range", "goal",
                 "waypoints", "first", "obstacles", "movers", "config")

    def __init__(self, occupancy: np.ndarray, cell_size: float, pose: tuple[float, float, float],
                 velocity: tuple[float, float], angles: np.ndarray, ray_range: float, goal: np.ndarray,
                 waypoints: np.ndarray, first: int, obstacles: np.ndarray, movers: DynamicObstacles | None,
                 config: EnvConfig):
        self.occupancy, self.cell_size = occupancy, cell_size
        self.x, self.y, self.heading = pose
        self.speed, self.yaw_rate = velocity
        self.angles, self.ray_range = angles, ray_range
        self.goal, self.waypoints, self.first = goal, waypoints, first  # goal (1, 2); waypoints (N, 2); next index
        self.obstacles, self.movers = obstacles, movers  # (M, 7) rows the rays see; the moving obstacles' controller
        self.config = config


Bounds = tuple[np.ndarray, np.ndarray]


def always(config: EnvConfig) -> bool:
    """A part every config has."""
    return True


@dataclass(frozen=True)
class SensorPart:
    """One run of the flat observation: name, bounds, how it is filled, and whether the goal mode keeps it."""

    name: str
    bounds: Callable[[EnvConfig], Bounds]  # (low, high) float64 arrays; their length is the part's size
    fill: Callable[[np.ndarray, Snapshot], None]  # writes the part's values into its slice (clipped afterwards)
    goal_mode: bool  # obs_mode="goal" keeps it in "observation" (False: it names the goal)
    layout_keys: tuple[str, ...]  # EnvConfig fields that fix its size and scale
    present: Callable[[EnvConfig], bool] = always  # whether the config has it (module functions: the env pickles)


def _goal_bounds(c: EnvConfig) -> Bounds:
    return np.full(2, -c.obs_distance_clip), np.full(2, c.obs_distance_clip)


def _fill_goal(out: np.ndarray, s: Snapshot) -> None:
    body_points_into(out, s.goal, 0, s.x, s.y, s.heading, s.config.obs_distance_clip)


def _waypoint_bounds(c: EnvConfig) -> Bounds:
    k, dc = c.n_waypoints, c.obs_distance_clip
    return np.full(2 * k, -dc), np.full(2 * k, dc)


def _fill_waypoints(out: np.ndarray, s: Snapshot) -> None:
    body_points_into(out, s.waypoints, s.first, s.x, s.y, s.heading, s.config.obs_distance_clip)


def _velocity_bounds(c: EnvConfig) -> Bounds:
    return np.array([-c.max_speed, -c.max_yaw_rate]), np.array([c.max_speed, c.max_yaw_rate])


def _fill_velocity(out: np.ndarray, s: Snapshot) -> None:
    out[0], out[1] = s.speed, s.yaw_rate


def _heading_bounds(c: EnvConfig) -> Bounds:
    return np.full(2, -1.0), np.full(2, 1.0)


def _fill_heading(out: np.ndarray, s: Snapshot) -> None:
    out[0], out[1] = math.cos(s.heading), math.sin(s.heading)


def _ray_bounds(c: EnvConfig) -> Bounds:
    return np.zeros(c.n_rays), np.full(c.n_rays, c.ray_range)


def _fill_rays(out: np.ndarray, s: Snapshot) -> None:
    cast_rays_obstacles_into(s.occupancy, s.cell_size, s.x, s.y, s.heading, s.angles, s.ray_range, s.obstacles, out)


def _obstacle_bounds(c: EnvConfig) -> Bounds:
    dc, vmax = c.obs_distance_clip, 2.0 * c.dynamic_obstacles.max_speed + 1e-6
    lo, hi = np.array([-dc, -dc, -vmax, -vmax]), np.array([dc, dc, vmax, vmax])
    return np.tile(lo, c.obs_obstacles), np.tile(hi, c.obs_obstacles)


def _has_obstacle_view(c: EnvConfig) -> bool:
    return c.obs_obstacles > 0


def _fill_obstacles(out: np.ndarray, s: Snapshot) -> None:
    k, dc = s.config.obs_obstacles, s.config.obs_distance_clip
    near = s.movers.nearest(s.x, s.y, s.heading, k, dc) if s.movers is not None else DynamicObstacles.empty_view(k, dc)
    out[:] = near.ravel()


#: the flat observation, in vector order (docs/environment.md describes each part)
PARTS: tuple[SensorPart, ...] = (
    SensorPart("goal", _goal_bounds, _fill_goal, False, ("obs_distance_clip",)),
    SensorPart("waypoints", _waypoint_bounds, _fill_waypoints, False, ("n_waypoints", "obs_distance_clip")),
    SensorPart("velocity", _velocity_bounds, _fill_velocity, True, ("max_speed", "max_yaw_rate")),
    SensorPart("heading", _heading_bounds, _fill_heading, True, ()),
    SensorPart("rays", _ray_bounds, _fill_rays, True, ("n_rays", "ray_range")),
    SensorPart("obstacles", _obstacle_bounds, _fill_obstacles, True, ("obs_obstacles", "obs_distance_clip"),
               present=_has_obstacle_view),
)


def layout_keys(parts: Sequence[SensorPart] = PARTS) -> tuple[str, ...]:
    """The config fields that fix the observation's layout and scale, each once, in the parts' order."""
    return tuple(dict.fromkeys(k for p in parts for k in p.layout_keys))


class ObservationLayout:
    """The parts present under one config: bounds, slices, the goal mode's index, and the fill of a flat vector."""

    def __init__(self, config: EnvConfig, parts: Sequence[SensorPart] = PARTS):
        self.parts = tuple(p for p in parts if p.present(config))
        bounds = [p.bounds(config) for p in self.parts]
        self.slices: dict[str, slice] = {}
        i = 0
        for p, (lo, _hi) in zip(self.parts, bounds, strict=True):
            self.slices[p.name] = slice(i, i + len(lo))
            i += len(lo)
        self.size = i
        self.part_bounds = {p.name: b for p, b in zip(self.parts, bounds, strict=True)}
        self.low = np.concatenate([b[0] for b in bounds]).astype(np.float32)
        self.high = np.concatenate([b[1] for b in bounds]).astype(np.float32)
        self.goal_index = np.concatenate([np.arange(self.slices[p.name].start, self.slices[p.name].stop)
                                          for p in self.parts if p.goal_mode])
        self._fills = tuple((p.fill, self.slices[p.name]) for p in self.parts)

    def flat(self, snapshot: Snapshot) -> np.ndarray:
        """A new float32 vector: every part filled in order, then clipped to the bounds."""
        obs = np.empty(self.size, dtype=np.float32)
        for fill, sl in self._fills:
            fill(obs[sl], snapshot)
        clip_into(obs, self.low, self.high)
        return obs

    def space(self, obs_mode: str, goal_low: np.ndarray, goal_high: np.ndarray) -> spaces.Space:
        """The observation space of ``obs_mode``; ``goal_low``/``goal_high`` bound the goal mode's positions."""
        if obs_mode == "flat":
            return spaces.Box(self.low, self.high, dtype=np.float32)
        if obs_mode == "goal":
            gi = self.goal_index
            return spaces.Dict({
                "observation": spaces.Box(self.low[gi], self.high[gi], dtype=np.float32),
                "achieved_goal": spaces.Box(goal_low, goal_high, dtype=np.float32),
                "desired_goal": spaces.Box(goal_low, goal_high, dtype=np.float32),
            })
        return spaces.Dict({name: spaces.Box(lo.astype(np.float32), hi.astype(np.float32), dtype=np.float32)
                            for name, (lo, hi) in self.part_bounds.items()})

    def view(self, obs: np.ndarray, obs_mode: str, achieved: np.ndarray | None = None,
             desired: np.ndarray | None = None) -> Any:
        """The observation of ``obs_mode`` from the flat vector (the goal mode adds the achieved and desired goals)."""
        if obs_mode == "flat":
            return obs
        if obs_mode == "goal":
            return {"observation": obs[self.goal_index], "achieved_goal": achieved, "desired_goal": desired}
        return {name: obs[sl].copy() for name, sl in self.slices.items()}


def goal_pair(achieved_goal: Any, desired_goal: Any) -> tuple[np.ndarray, np.ndarray]:
    """``compute_reward``'s goals as float arrays of shape (..., 2), broadcastable to each other and finite, else a
    ValueError naming the shapes (a None or NaN would otherwise score as reached, a wrong last axis as a distance)."""
    want = "compute_reward needs achieved_goal and desired_goal of shape (..., 2) (x, y in m), broadcastable to each other"
    try:
        a, d = np.asarray(achieved_goal, dtype=np.float64), np.asarray(desired_goal, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{want}; got {achieved_goal!r:.60} and {desired_goal!r:.60}") from None
    ok = a.ndim >= 1 and d.ndim >= 1 and a.shape[-1] == 2 == d.shape[-1]
    try:
        np.broadcast_shapes(a.shape, d.shape)
    except ValueError:
        ok = False
    if not ok:
        raise ValueError(f"{want}; got shapes {a.shape} and {d.shape}")
    if not (np.isfinite(a).all() and np.isfinite(d).all()):
        raise ValueError(f"compute_reward needs finite goals; got a NaN, an infinity or None in achieved_goal (shape "
                         f"{a.shape}) or desired_goal (shape {d.shape})")
    return a, d
