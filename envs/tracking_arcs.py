"""A tracker for kinematic plans: follows the poses of ``lattice`` / ``hybrid-astar``, turning while it drives and
reversing where the plan reverses (standalone: not wired into :mod:`envs.env` yet).

The plan (``PlanResult.motion``, grid frame, and ``PlanResult.directions``) is cut into segments at every
change of direction (forward, reverse, rotation in place). On a driving segment the tracker runs pure
pursuit towards a lookahead point on the segment (for a reverse segment in the frame of the vehicle's
rear, with a negative speed), slowing to stop at the segment's end (a cusp or the goal); on a rotation
segment it turns in place to the segment's final heading. ``kinematics="car-like"`` clamps the
curvature to ``1 / min_radius`` and refuses a plan with rotations in place, so the vehicle never turns
on the spot; ``"diff-drive"`` limits only the turn rate. Commands are ``(v m/s, w rad/s)``;
:func:`simulate` integrates them with unicycle kinematics for tests and offline checks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

KINEMATICS = ("diff-drive", "car-like")


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


@dataclass
class ArcTracker:
    """Pure pursuit over the segments of a kinematic plan (see the module docstring)."""

    poses: np.ndarray
    directions: np.ndarray
    kinematics: str = "diff-drive"
    min_radius: float = 1.0
    v_max: float = 0.8
    w_max: float = 1.5
    accel: float = 0.5
    lookahead: float = 0.3
    goal_tolerance: float = 0.03
    heading_tolerance: float = math.radians(2.0)
    segments: list[tuple[int, int, int]] = field(default_factory=list, init=False)
    index: int = field(default=0, init=False)

    def __post_init__(self) -> None:
        self.poses = np.asarray(self.poses, dtype=float).reshape(-1, 3)
        self.directions = np.asarray(self.directions, dtype=np.int64).reshape(-1)
        if len(self.poses) < 2 or len(self.directions) != len(self.poses):
            raise ValueError(f"a plan needs at least 2 poses and one direction per pose, got {len(self.poses)} poses "
                             f"and {len(self.directions)} directions")
        if self.kinematics not in KINEMATICS:
            raise ValueError(f"kinematics must be one of {', '.join(KINEMATICS)}, got {self.kinematics!r}")
        for name in ("min_radius", "v_max", "w_max", "accel", "lookahead", "goal_tolerance"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive number, got {v!r}")
        if self.kinematics == "car-like" and (self.directions[1:] == 0).any():
            k = int(np.nonzero(self.directions[1:] == 0)[0][0]) + 1
            raise ValueError(f"a car-like vehicle cannot turn in place, but the plan rotates in place at pose {k}")
        # segments: (first pose, last pose, direction); pose k's direction is that of the motion reaching it
        start = 0
        for k in range(2, len(self.poses) + 1):
            if k == len(self.poses) or self.directions[k] != self.directions[k - 1]:
                self.segments.append((start, k - 1, int(self.directions[k - 1])))
                start = k - 1

    @property
    def done(self) -> bool:
        return self.index >= len(self.segments)

    def command(self, x: float, y: float, yaw: float) -> tuple[float, float]:
        """``(v, w)`` for the vehicle at pose (x, y, yaw); (0, 0) once the last segment is done."""
        while not self.done:
            first, last, d = self.segments[self.index]
            ex, ey, et = self.poses[last]
            if d == 0:
                err = _wrap(et - yaw)
                if abs(err) <= self.heading_tolerance:
                    self.index += 1
                    continue
                return 0.0, float(np.clip(2.0 * err, -self.w_max, self.w_max))
            dist_end = math.hypot(ex - x, ey - y)
            # done when close, or when the end is behind the vehicle along the driving direction
            fwd = (ex - x) * math.cos(yaw) + (ey - y) * math.sin(yaw)
            if dist_end <= self.goal_tolerance or (dist_end < 2 * self.lookahead and d * fwd < 0):
                self.index += 1
                continue
            return self._pursue(x, y, yaw, first, last, d, dist_end)
        return 0.0, 0.0

    def _pursue(self, x, y, yaw, first, last, d, dist_end) -> tuple[float, float]:
        seg = self.poses[first:last + 1, :2]
        near = first + int(np.argmin(np.hypot(seg[:, 0] - x, seg[:, 1] - y)))
        target = self.poses[last, :2]
        for k in range(near, last + 1):
            if math.hypot(self.poses[k, 0] - x, self.poses[k, 1] - y) >= self.lookahead:
                target = self.poses[k, :2]
                break
        heading = yaw if d > 0 else yaw + math.pi  # reversing: steer the rear
        dx, dy = target[0] - x, target[1] - y
        alpha = _wrap(math.atan2(dy, dx) - heading)
        ld = max(math.hypot(dx, dy), 1e-6)
        kappa = 2.0 * math.sin(alpha) / ld
        if self.kinematics == "car-like":
            kappa = float(np.clip(kappa, -1.0 / self.min_radius, 1.0 / self.min_radius))
        speed = min(self.v_max, math.sqrt(2.0 * self.accel * dist_end) + 0.02)
        if abs(kappa) * speed > self.w_max:
            speed = self.w_max / abs(kappa)
        # reversing, the rear is the front: its heading (yaw + pi) turns at speed * kappa, and so does yaw
        return (speed if d > 0 else -speed), speed * kappa


def simulate(tracker: ArcTracker, dt: float = 0.05, max_steps: int = 20000) -> tuple[np.ndarray, np.ndarray]:
    """Drive the tracker from the plan's first pose with unicycle kinematics: (poses (T, 3), commands (T - 1, 2))."""
    x, y, t = (float(v) for v in tracker.poses[0])
    out = [(x, y, t)]
    cmds = []
    for _ in range(max_steps):
        v, w = tracker.command(x, y, t)
        if tracker.done:
            break
        cmds.append((v, w))
        if abs(w) > 1e-9 and abs(v) > 1e-12:
            r = v / w
            x += r * (math.sin(t + w * dt) - math.sin(t))
            y += -r * (math.cos(t + w * dt) - math.cos(t))
        else:
            x += v * dt * math.cos(t)
            y += v * dt * math.sin(t)
        t += w * dt
        out.append((x, y, t))
    return np.array(out), np.array(cmds).reshape(-1, 2)
