"""The pymunk world: obstacle cells as static boxes, walls, and a differential-drive AGV with floor friction.

The AGV is a dynamic rectangle (x axis = forward). As in pymunk's ``examples/tank.py`` it is dragged
by a kinematic *control body* through a ``PivotJoint`` (linear floor friction) and a ``GearJoint``
(angular floor friction), both with ``max_bias = 0`` so that they only match velocities, with a
force limit of ``traction * mass * g``. Each substep the control body gets the commanded forward
speed along the AGV's current heading and the commanded yaw rate, after rate limiting by the
acceleration limits; there is no sideways command, so the friction joints also stop side slip.
When the AGV pushes into an obstacle the joints give way at their force limit and it stops.

Contacts between the AGV and obstacles/walls are counted by ``space.on_collision`` callbacks that
are bound methods of :class:`World`; a *collision* is one period of continuous contact (touching
two boxes at once, or sliding from one to the next, is one collision), and ``contact_time`` sums
the seconds spent touching. The space is rebuilt, not copied, on every reset; pickling a world
stores its map, parameters and the AGV's state and rebuilds the space on load.

Moving obstacles (:mod:`envs.dynamic`) are kinematic bodies (:meth:`World.add_obstacles`) with their
own collision type: they push the AGV but ignore the walls and each other (their motion keeps them
apart). ``static_collisions`` and ``dynamic_collisions`` count the periods of contact with cells and
walls and with moving obstacles; ``collisions`` counts periods of any contact, so without moving
obstacles it equals ``static_collisions``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
import pymunk

from agv_aco.core.grid import GridMap

AGV_TYPE = 1
OBSTACLE_TYPE = 2
DYNAMIC_TYPE = 3
GRAVITY = 9.81


@dataclass(frozen=True)
class AGVSpec:
    """Footprint (m), mass (kg), drive limits and friction of the AGV."""

    length: float = 0.6
    width: float = 0.4
    mass: float = 20.0
    max_speed: float = 1.0  # m/s, forward and reverse
    max_yaw_rate: float = 1.5  # rad/s
    max_accel: float = 1.5  # m/s^2
    max_yaw_accel: float = 6.0  # rad/s^2
    traction: float = 1.0  # floor friction coefficient of the drive joints
    friction: float = 0.4  # AGV against obstacles

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
                raise ValueError(f"{f.name} must be a finite number > 0, got {value!r}")


def merge_boxes(occ: np.ndarray) -> list[tuple[int, int, int, int]]:
    """Cover the blocked cells with few rectangles ``(row0, col0, row1, col1)`` (inclusive-exclusive)."""
    h, w = occ.shape
    open_runs: dict[tuple[int, int], int] = {}  # (c0, c1) -> first row of a run growing downwards
    out: list[tuple[int, int, int, int]] = []
    for r in range(h + 1):
        runs = set()
        if r < h:
            c = 0
            row = occ[r]
            while c < w:
                if row[c]:
                    c0 = c
                    while c < w and row[c]:
                        c += 1
                    runs.add((c0, c))
                else:
                    c += 1
        for key in list(open_runs):
            if key not in runs:
                out.append((open_runs.pop(key), key[0], r, key[1]))
        for key in runs:
            open_runs.setdefault(key, r)
    return out


class World:
    """A pymunk space with the map's obstacles, walls and one AGV; ``step`` advances it under a command."""

    def __init__(self, grid: GridMap, spec: AGVSpec | None = None, dt: float = 0.02,
                 pose: tuple[float, float, float] | None = None, iterations: int = 10):
        if not (dt > 0 and math.isfinite(dt)):
            raise ValueError(f"physics_dt must be a finite number > 0, got {dt!r}")
        self.grid = grid
        self.spec = spec or AGVSpec()
        self.dt = float(dt)
        self.iterations = int(iterations)
        if pose is None:
            pose = (*grid.centre((0, 0)), 0.0)
        self.build(grid, pose)

    # --- construction ----------------------------------------------------------------------------
    def build(self, grid: GridMap, pose: tuple[float, float, float]) -> None:
        """(Re)build the space for ``grid`` with the AGV at rest at ``pose`` (x, y, heading)."""
        self.grid = grid
        s = self.spec
        space = pymunk.Space()
        space.iterations = self.iterations
        space.collision_slop = 0.005
        static = space.static_body
        l, h, w = grid.cell_size, grid.height, grid.width
        shapes = []
        for r0, c0, r1, c1 in merge_boxes(grid.occupancy):
            x0, x1 = c0 * l, c1 * l
            y0, y1 = (h - r1) * l, (h - r0) * l
            shapes.append(pymunk.Poly(static, [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]))
        t = max(1.0, l)  # walls: thick boxes just outside the map
        xw, yh = w * l, h * l
        for x0, y0, x1, y1 in ((-t, -t, 0.0, yh + t), (xw, -t, xw + t, yh + t), (0.0, -t, xw, 0.0), (0.0, yh, xw, yh + t)):
            shapes.append(pymunk.Poly(static, [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]))
        for sh in shapes:
            sh.friction = s.friction
            sh.elasticity = 0.0
            sh.collision_type = OBSTACLE_TYPE
        space.add(*shapes)

        body = pymunk.Body(s.mass, pymunk.moment_for_box(s.mass, (s.length, s.width)))
        body.position = (float(pose[0]), float(pose[1]))
        body.angle = float(pose[2])
        box = pymunk.Poly.create_box(body, (s.length, s.width))
        box.friction = s.friction
        box.elasticity = 0.0
        box.collision_type = AGV_TYPE
        control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        control.position = body.position
        control.angle = body.angle
        pivot = pymunk.PivotJoint(control, body, (0, 0), (0, 0))
        pivot.max_bias = 0.0
        pivot.max_force = s.traction * s.mass * GRAVITY
        gear = pymunk.GearJoint(control, body, 0.0, 1.0)
        gear.max_bias = 0.0
        # friction torque of a uniformly loaded rectangle, about mu * m * g * (mean distance to centre)
        gear.max_force = s.traction * s.mass * GRAVITY * 0.5 * math.hypot(s.length, s.width)
        space.add(body, box, control, pivot, gear)
        space.on_collision(AGV_TYPE, OBSTACLE_TYPE, begin=self._on_begin, separate=self._on_separate)
        space.on_collision(AGV_TYPE, DYNAMIC_TYPE, begin=self._on_begin_dyn, separate=self._on_separate_dyn)

        self.space, self.body, self.control, self.shape = space, body, control, box
        self.v_cmd = 0.0  # rate-limited commands actually applied (m/s, rad/s)
        self.w_cmd = 0.0
        self.time = 0.0
        self.collisions = 0
        self.static_collisions = 0
        self.dynamic_collisions = 0
        self.contact_time = 0.0
        self._touching = 0
        self._touching_dyn = 0
        self._resumed_dyn = False
        self.obstacle_bodies: list[pymunk.Body] = []
        self.obstacle_shapes_spec: list[tuple[int, float, float]] = []  # (kind 0 disc / 1 rect, a, b) per obstacle
        self._resumed_contact = False  # restored from a pickle while touching: the next begin is not new
        self.collision_log: list[tuple[float, float, float]] = []  # (time s, x, y) at the start of each collision

    # --- collision callbacks (bound methods, so the world pickles by rebuilding) ------------------
    def _on_begin(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        if self._touching == 0 and not self._resumed_contact:
            if self._touching_dyn == 0:
                self.collisions += 1
                p = self.body.position
                self.collision_log.append((self.time, p.x, p.y))
            self.static_collisions += 1
        self._touching += 1

    def _on_separate(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        self._touching = max(0, self._touching - 1)

    def _on_begin_dyn(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        if self._touching_dyn == 0 and not self._resumed_dyn:
            if self._touching == 0 and not self._resumed_contact:
                self.collisions += 1
                p = self.body.position
                self.collision_log.append((self.time, p.x, p.y))
            self.dynamic_collisions += 1
        self._touching_dyn += 1

    def _on_separate_dyn(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        self._touching_dyn = max(0, self._touching_dyn - 1)

    @property
    def in_contact(self) -> bool:
        """True while the AGV touches an obstacle, a wall or a moving obstacle."""
        return self._touching > 0 or self._touching_dyn > 0

    @property
    def in_static_contact(self) -> bool:
        """True while the AGV touches a cell square or a wall."""
        return self._touching > 0

    @property
    def in_dynamic_contact(self) -> bool:
        """True while the AGV touches a moving obstacle."""
        return self._touching_dyn > 0

    # --- moving obstacles ------------------------------------------------------------------------
    def add_obstacles(self, shapes: list[tuple[int, float, float]], poses: np.ndarray) -> None:
        """Add kinematic obstacles: ``shapes[i] = (kind, a, b)`` (0: disc of radius a; 1: rectangle a x b half-sizes)
        at ``poses[i] = (x, y, heading)``."""
        for (kind, a, b), (x, y, th) in zip(shapes, np.asarray(poses, dtype=float).reshape(-1, 3), strict=True):
            body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
            body.position = (float(x), float(y))
            body.angle = float(th)
            shape = pymunk.Circle(body, float(a)) if kind == 0 else pymunk.Poly.create_box(body, (2.0 * a, 2.0 * b))
            shape.friction = self.spec.friction
            shape.elasticity = 0.0
            shape.collision_type = DYNAMIC_TYPE
            self.space.add(body, shape)
            self.obstacle_bodies.append(body)
            self.obstacle_shapes_spec.append((int(kind), float(a), float(b)))

    def set_obstacle_motion(self, poses: np.ndarray | None, velocities: np.ndarray, yaw_rates: np.ndarray) -> None:
        """Give each obstacle the velocity it keeps over the next substeps (and place it at ``poses[i]``, if given)."""
        for i, body in enumerate(self.obstacle_bodies):
            if poses is not None:
                body.position = (float(poses[i, 0]), float(poses[i, 1]))
                body.angle = float(poses[i, 2])
            body.velocity = (float(velocities[i, 0]), float(velocities[i, 1]))
            body.angular_velocity = float(yaw_rates[i])

    # --- state -----------------------------------------------------------------------------------
    @property
    def pose(self) -> tuple[float, float, float]:
        """(x, y, heading) in the paper's frame; heading in (-pi, pi], 0 = +x (east), counter-clockwise."""
        p = self.body.position
        a = math.remainder(self.body.angle, math.tau)
        return p.x, p.y, a

    @property
    def velocity(self) -> tuple[float, float]:
        """(forward speed m/s, yaw rate rad/s) of the AGV body."""
        b = self.body
        v = b.velocity
        r = b.rotation_vector
        return v.x * r.x + v.y * r.y, b.angular_velocity

    # --- stepping --------------------------------------------------------------------------------
    def step(self, speed: float, yaw_rate: float, n: int = 1) -> None:
        """Advance ``n`` substeps of ``dt`` under a (speed m/s, yaw rate rad/s) command, clipped and rate limited."""
        s = self.spec
        speed = min(s.max_speed, max(-s.max_speed, speed))
        yaw_rate = min(s.max_yaw_rate, max(-s.max_yaw_rate, yaw_rate))
        dv, dw = s.max_accel * self.dt, s.max_yaw_accel * self.dt
        body, control, space, dt = self.body, self.control, self.space, self.dt
        for _ in range(n):
            self.v_cmd += min(dv, max(-dv, speed - self.v_cmd))
            self.w_cmd += min(dw, max(-dw, yaw_rate - self.w_cmd))
            r = body.rotation_vector
            control.velocity = (r.x * self.v_cmd, r.y * self.v_cmd)
            control.angular_velocity = self.w_cmd
            space.step(dt)
            self._resumed_contact = False
            self._resumed_dyn = False
            if self._touching or self._touching_dyn:
                self.contact_time += dt
        self.time += n * dt

    # --- pickling --------------------------------------------------------------------------------
    def __getstate__(self) -> dict:
        b = self.body
        return {
            "grid": self.grid, "spec": self.spec, "dt": self.dt, "iterations": self.iterations,
            "pose": (b.position.x, b.position.y, b.angle), "vel": (b.velocity.x, b.velocity.y, b.angular_velocity),
            "cmd": (self.v_cmd, self.w_cmd), "counters": (self.time, self.collisions, self.contact_time),
            "touching": self._touching > 0, "log": list(self.collision_log),
            "dyn": (list(self.obstacle_shapes_spec),
                    [(o.position.x, o.position.y, o.angle, o.velocity.x, o.velocity.y, o.angular_velocity)
                     for o in self.obstacle_bodies],
                    self.static_collisions, self.dynamic_collisions, self._touching_dyn > 0),
        }

    def __setstate__(self, state: dict) -> None:
        self.spec, self.dt, self.iterations = state["spec"], state["dt"], state["iterations"]
        self.build(state["grid"], state["pose"])
        vx, vy, w = state["vel"]
        self.body.velocity = (vx, vy)
        self.body.angular_velocity = w
        self.v_cmd, self.w_cmd = state["cmd"]
        self.time, self.collisions, self.contact_time = state["counters"]
        self._resumed_contact = state["touching"]
        self.collision_log = list(state["log"])
        shapes, motion, self.static_collisions, self.dynamic_collisions, self._resumed_dyn = state.get(
            "dyn", ([], [], self.collisions, 0, False))
        if shapes:
            m = np.asarray(motion, dtype=float).reshape(-1, 6)
            self.add_obstacles(shapes, m[:, :3])
            self.set_obstacle_motion(m[:, :3], m[:, 3:5], m[:, 5])
