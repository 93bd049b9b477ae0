"""The one episode loop (reset, act until the episode ends or a stop rule fires) and the counters of one episode.

The tracker's :func:`envs.tracking.drive`, the evaluation's rollout and the RL evaluation all drive
through :func:`run_episode`, so an episode means the same thing everywhere.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from envs.progress import PathProgress
from envs.vehicle import Contacts

#: the reward terms of info["rewards"], in the order they are summed
REWARD_TERMS = ("progress", "collision", "contact", "time", "goal")


@dataclass
class Episode:
    """How an episode ended: the last info, the flags of the last step, whether ``stop`` ended it, and its steps."""

    info: dict[str, Any]
    terminated: bool
    truncated: bool
    stopped: bool
    steps: int


def run_episode(env: gym.Env, act: Callable[[Any], Any], *, seed: int | None = None, options: dict | None = None,
                on_reset: Callable[[], None] | None = None, stop: Callable[[dict[str, Any]], bool] | None = None) -> Episode:
    """Reset ``env`` (``seed``, ``options``), call ``on_reset``, then step with ``act(obs)`` until it ends.

    ``stop(info)`` is called with the reset info and after every step that did not end the episode;
    when it returns True the episode is cut there (``stopped``), e.g. a run that makes no progress.
    """
    obs, info = env.reset(seed=seed, options=options)
    if on_reset is not None:
        on_reset()
    if stop is not None:
        stop(info)
    steps = 0
    while True:
        obs, _, terminated, truncated, info = env.step(act(obs))
        steps += 1
        if terminated or truncated:
            return Episode(info, bool(terminated), bool(truncated), False, steps)
        if stop is not None and stop(info):
            return Episode(info, False, False, True, steps)


class EpisodeState:
    """The per-episode counters of :class:`envs.env.AGVGridEnv`: progress, distance, turns, clearances, reward terms.

    ``reset`` builds a new one (so nothing of the last episode survives); ``step`` feeds it the pose
    after the physics (:meth:`moved`), the clearances (:meth:`clear_of`) and the contact counters
    (:meth:`score`), in that order.
    """

    def __init__(self, waypoints: np.ndarray, progress: PathProgress, x: float, y: float, turn_distance: float):
        self.waypoints = waypoints  # (N, 2) polyline driven (the goal alone when goal-only); replace_path swaps it
        self.progress = progress
        self.progress_offset = 0.0  # metres reached on the paths before the last replace_path
        self.wp_lead = 0  # 1 after replace_path put the AGV's position before the new path's cells
        self.turn_distance = turn_distance  # m a new direction of travel must last to count as a turn
        self.last_xy = (x, y)
        self.trace = [(x, y)]
        self.distance = 0.0
        self.turns = 0
        self._stable_oct: int | None = None
        self._cand_oct: int | None = None
        self._cand_dist = 0.0
        self.last_collisions = 0
        self.last_contact = 0.0
        self.success = False
        self.last_cost = 0.0
        self.last_terms = dict.fromkeys(REWARD_TERMS, 0.0)
        progress.update(x, y)
        self.deviation = self.max_deviation = progress.deviation(x, y)
        self.phi = progress.potential(x, y)
        self.clearance = self.min_clearance = self.sum_clearance = math.nan
        self.n_clearance = 0
        self.dynamic_clearance = self.min_dynamic_clearance = math.inf

    def clear_of(self, clearance: float, dynamic: float | None) -> None:
        """Record this step's footprint clearance to the map and, with moving obstacles, to them (m)."""
        if self.n_clearance == 0:
            self.min_clearance = self.sum_clearance = clearance
        else:
            self.min_clearance = min(self.min_clearance, clearance)
            self.sum_clearance += clearance
        self.clearance = clearance
        self.n_clearance += 1
        if dynamic is not None:
            self.dynamic_clearance = dynamic
            self.min_dynamic_clearance = min(self.min_dynamic_clearance, dynamic)

    def moved(self, x: float, y: float) -> float:
        """The AGV's centre is now at (x, y): distance, turns, trace, progress and deviation; returns the new potential."""
        self.distance += math.hypot(x - self.last_xy[0], y - self.last_xy[1])
        self._count_turn(x, y)
        self.last_xy = (x, y)
        self.trace.append((x, y))
        self.progress.update(x, y)
        self.deviation = self.progress.deviation(x, y)
        self.max_deviation = max(self.max_deviation, self.deviation)
        return self.progress.potential(x, y)

    def _count_turn(self, x: float, y: float) -> None:
        """Turns of the driven trajectory: a new 8-way direction of travel held for ``turn_distance`` m."""
        dx, dy = x - self.last_xy[0], y - self.last_xy[1]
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
        if self._cand_dist >= self.turn_distance:
            if self._stable_oct is not None:
                self.turns += 1
            self._stable_oct, self._cand_oct, self._cand_dist = octant, None, 0.0

    def score(self, phi: float, collisions: int, contact_time: float, reached: bool, weights: dict[str, float],
              step_dt: float) -> tuple[float, int]:
        """The step's reward (the weighted terms of :data:`REWARD_TERMS`, summed in order) and its new collisions."""
        new_coll = collisions - self.last_collisions
        new_contact = contact_time - self.last_contact
        self.last_collisions, self.last_contact = collisions, contact_time
        rw = weights
        terms = {"progress": rw["progress"] * (phi - self.phi), "collision": rw["collision"] * new_coll,
                 "contact": rw["contact"] * new_contact, "time": rw["time"] * step_dt,
                 "goal": rw["goal"] if reached else 0.0}
        reward = terms["progress"] + terms["collision"] + terms["contact"] + terms["time"] + terms["goal"]
        self.last_terms = terms
        self.last_cost = float(new_coll) + float(new_contact)
        self.phi = phi
        self.success = reached
        return reward, new_coll

    def replace_path(self, cells_xy: np.ndarray, pose: tuple[float, float, float], goal_xy: tuple[float, float],
                     tolerance: float) -> None:
        """Drive the cell centres ``cells_xy`` from here on; progress stays continuous, the potential does not jump."""
        x, y = pose[0], pose[1]
        self.progress_offset += self.progress.s
        wp = cells_xy
        if len(wp) == 1 or math.hypot(wp[0, 0] - x, wp[0, 1] - y) > 1e-9:
            wp = np.vstack(([x, y], wp))  # the polyline starts at the AGV, so progress and deviation mean the same
        self.wp_lead, self.waypoints = len(wp) - len(cells_xy), wp
        self.progress = PathProgress(wp, goal_xy, tolerance)
        self.progress.update(x, y)
        self.phi = self.progress.potential(x, y)

    def info(self, contacts: Contacts, pose: tuple[float, float, float], velocity: tuple[float, float], time_s: float,
             n_waypoints: int) -> dict[str, Any]:
        """The env's ``info`` dict (the env's docstring lists the keys) from these counters and the vehicle's contacts."""
        c = contacts
        return {
            "is_success": self.success, "collisions": c.collisions, "static_collisions": c.by_kind["static"],
            "dynamic_collisions": c.by_kind["dynamic"], "dynamic_clearance": self.dynamic_clearance,
            "min_dynamic_clearance": self.min_dynamic_clearance, "contact_time_s": c.contact_time,
            "in_contact": c.in_contact, "clearance": self.clearance, "min_clearance": self.min_clearance,
            "mean_clearance": self.sum_clearance / self.n_clearance, "distance_travelled": self.distance,
            "waypoint_index": self.progress.index, "n_waypoints": n_waypoints,
            "path_length": self.progress_offset + self.progress.length,
            "path_progress": self.progress_offset + self.progress.s, "path_deviation": self.deviation,
            "max_path_deviation": self.max_deviation, "turns": self.turns, "pose": pose, "velocity": velocity,
            "time_s": time_s, "cost": self.last_cost, "rewards": dict(self.last_terms),
        }
