"""Moving obstacles in AGVGridEnv: checkers, determinism, walls, rays against pymunk and geometry, info, render."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pymunk
import pytest
from gymnasium.utils.env_checker import check_env

from agv_aco.core.grid import GridMap
from envs.dynamic import DynamicObstaclesRule, DynamicSpec
from envs.env import AGVGridEnv
from envs.sensors import cast_rays_obstacles, footprint_clearance, obstacle_clearance

RANDOM_MAP = {"size": 14, "density": 0.15}


def test_checkers_pass_with_moving_obstacles() -> None:
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    check_env(AGVGridEnv(map=RANDOM_MAP, dynamic_obstacles=4), skip_render_check=True)
    kw = {"dynamic_obstacles": {"count": 3, "behaviour": "crossing"}, "obs_obstacles": 2}
    check_env(AGVGridEnv(map=RANDOM_MAP, **kw), skip_render_check=True)
    sb3_check_env(AGVGridEnv(map=RANDOM_MAP, **kw), warn=False)
    env = AGVGridEnv(map=RANDOM_MAP, dynamic_obstacles=2, obs_obstacles=3, obs_mode="dict")
    check_env(env, skip_render_check=True)


def _motion(seed: int, behaviour: str = "wander") -> np.ndarray:
    env = AGVGridEnv(map=RANDOM_MAP, dynamic_obstacles={"count": 5, "behaviour": behaviour}, time_limit=20)
    env.reset(seed=seed)
    out = [env.obstacle_positions()]
    for _ in range(60):
        env.step(np.array([0.6, 0.2], np.float32))
        out.append(env.obstacle_positions())
    return np.array(out)


@pytest.mark.parametrize("behaviour", ["wander", "crossing", "patrol"])
def test_same_seed_same_motion(behaviour: str) -> None:
    a, b = _motion(3, behaviour), _motion(3, behaviour)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, _motion(4, behaviour))
    assert np.abs(np.diff(a, axis=0)).max() > 0.01  # they move


def test_default_draws_nothing_and_keeps_the_observation() -> None:
    """dynamic_obstacles=0 (the default): no obstacle, the same observations and the same np_random state."""
    env, bare = AGVGridEnv(map=RANDOM_MAP, dynamic_obstacles=0), AGVGridEnv(map=RANDOM_MAP)
    o1, _ = env.reset(seed=5)
    o2, _ = bare.reset(seed=5)
    assert np.array_equal(o1, o2) and env.obstacle_positions().shape == (0, 2)
    assert env.np_random.bit_generator.state == bare.np_random.bit_generator.state
    for _ in range(20):
        o1, r1, *_ = env.step(np.array([1.0, 0.3], np.float32))
        o2, r2, _, _, info = bare.step(np.array([1.0, 0.3], np.float32))
        assert np.array_equal(o1, o2) and r1 == r2
    assert info["dynamic_collisions"] == 0 and info["static_collisions"] == info["collisions"]
    assert info["min_dynamic_clearance"] == math.inf


def test_soak_obstacles_never_inside_walls_or_each_other() -> None:
    worst_wall, worst_pair = math.inf, math.inf
    for behaviour in ("wander", "crossing", "patrol"):
        env = AGVGridEnv(map={"size": 12, "density": 0.25}, dynamic_obstacles={"count": 8, "behaviour": behaviour},
                         time_limit=30)
        for ep in range(2):
            env.reset(seed=ep)
            g = env.grid
            for _ in range(250):
                _, _, term, trunc, _ = env.step(env.action_space.sample())
                ob = env.obstacles
                for x, y, kind, a, b, c, s in ob:
                    if kind == 0:  # the disc's bounding square: a lower bound on the disc's clearance
                        d = footprint_clearance(g.occupancy, g.cell_size, x, y, 0.0, 2 * a, 2 * a)
                    else:
                        d = footprint_clearance(g.occupancy, g.cell_size, x, y, math.atan2(s, c), 2 * a, 2 * b)
                    worst_wall = min(worst_wall, d)
                rad = env.world.movers.radius
                for i in range(len(ob)):
                    for j in range(i + 1, len(ob)):
                        worst_pair = min(worst_pair, math.dist(ob[i, :2], ob[j, :2]) - rad[i] - rad[j])
                for body, row in zip(env.world.obstacle_bodies, ob, strict=True):  # pymunk agrees
                    assert math.dist(tuple(body.position), row[:2]) < 1e-6
                if term or trunc:
                    break
    assert worst_wall > 0.1
    assert worst_pair > 0.0


def test_spawn_keeps_clear_of_the_agv_start() -> None:
    env = AGVGridEnv(map=RANDOM_MAP, dynamic_obstacles={"count": 10, "min_start_distance": 3.0})
    for seed in range(5):
        env.reset(seed=seed)
        x, y, _ = env.pose
        d = np.hypot(*(env.obstacle_positions() - (x, y)).T)
        assert d.min() >= 3.0 - 1e-9


def test_rays_hit_obstacles_at_the_analytic_distance_and_agree_with_pymunk() -> None:
    g = GridMap(np.zeros((10, 10), bool))
    # a disc of r = 0.25 at (6, 5) and a rectangle 0.6 x 0.4 at (2, 5), rotated 30 degrees
    th = math.radians(30.0)
    obst = np.array([[6.0, 5.0, 0, 0.25, 0.25, 1.0, 0.0], [2.0, 5.0, 1, 0.3, 0.2, math.cos(th), math.sin(th)]])
    x, y = 4.0, 5.0
    angles = np.linspace(0, 2 * math.pi, 720, endpoint=False)
    rays = cast_rays_obstacles(g.occupancy, 1.0, x, y, 0.0, angles, 8.0, obst)
    assert rays[0] == pytest.approx(2.0 - 0.25, abs=1e-12)  # straight at the disc
    # pymunk segment queries against the same shapes (and the map's walls)
    space = pymunk.Space()
    body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
    body.position = (6.0, 5.0)
    rb = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
    rb.position, rb.angle = (2.0, 5.0), th
    walls = [pymunk.Segment(space.static_body, a, b, 0.0) for a, b in
             (((0, 0), (10, 0)), ((10, 0), (10, 10)), ((10, 10), (0, 10)), ((0, 10), (0, 0)))]
    space.add(body, pymunk.Circle(body, 0.25), rb, pymunk.Poly.create_box(rb, (0.6, 0.4)), *walls)
    space.reindex_shapes_for_body(body)
    space.reindex_shapes_for_body(rb)
    worst = 0.0
    for a, r in zip(angles, rays, strict=True):
        end = (x + 8.0 * math.cos(a), y + 8.0 * math.sin(a))
        hit = space.segment_query_first((x, y), end, 0.0, pymunk.ShapeFilter())
        expect = 8.0 if hit is None else hit.alpha * 8.0
        worst = max(worst, abs(min(expect, 8.0) - r))
    assert worst < 1e-6
    # the rectangle's near face: along the ray at 180 degrees the distance is known in closed form
    t = rays[360]
    px = x - t
    local = np.array([[math.cos(th), math.sin(th)], [-math.sin(th), math.cos(th)]]) @ np.array([px - 2.0, 0.0])
    assert max(abs(local[0]) - 0.3, abs(local[1]) - 0.2) == pytest.approx(0.0, abs=1e-9)


def test_obstacle_clearance_is_the_geometric_distance() -> None:
    disc = np.array([[3.0, 0.0, 0, 0.25, 0.25, 1.0, 0.0]])
    assert obstacle_clearance(0.0, 0.0, 0.0, 0.6, 0.4, disc) == pytest.approx(3.0 - 0.3 - 0.25)
    rect = np.array([[0.0, 2.0, 1, 0.3, 0.2, 1.0, 0.0]])
    assert obstacle_clearance(0.0, 0.0, 0.0, 0.6, 0.4, rect) == pytest.approx(2.0 - 0.4)
    assert obstacle_clearance(0.0, 0.0, 0.0, 0.6, 0.4, np.zeros((0, 7))) == math.inf
    assert obstacle_clearance(0.0, 0.0, 0.0, 0.6, 0.4, np.array([[0.1, 0.1, 0, 0.25, 0.25, 1, 0]])) == 0.0


def test_info_positions_observation_render_and_pickle() -> None:
    env = AGVGridEnv(map=RANDOM_MAP, dynamic_obstacles={"count": 3, "kinds": ["person", "agv"]}, obs_obstacles=2,
                     render_mode="rgb_array")
    obs, info = env.reset(seed=1)
    assert env.obstacle_positions().shape == (3, 2) and env.obstacle_velocities().shape == (3, 2)
    assert obs.shape == env.observation_space.shape and env.obs_slices["obstacles"].stop == obs.shape[0]
    for key in ("dynamic_collisions", "static_collisions", "min_dynamic_clearance"):
        assert key in info
    for _ in range(5):
        obs, *_ , info = env.step(np.array([0.5, 0.0], np.float32))
    assert env.observation_space.contains(obs)
    frame = env.render()
    bare = AGVGridEnv(map=env.grid, start=env.start, goal=env.goal, render_mode="rgb_array")
    bare.reset(seed=1)
    assert frame.shape == bare.render().shape
    from envs.render import OTHER_AGV, PERSON

    assert (frame.reshape(-1, 3) == PERSON).all(axis=1).any() or (frame.reshape(-1, 3) == OTHER_AGV).all(axis=1).any()
    clone = pickle.loads(pickle.dumps(env))
    a, b = clone.step(np.array([0.5, 0.1], np.float32)), env.step(np.array([0.5, 0.1], np.float32))
    assert np.allclose(a[0], b[0]) and np.allclose(clone.obstacle_positions(), env.obstacle_positions())


def test_yield_to_agv_keeps_them_off_the_agv() -> None:
    g = GridMap(np.zeros((3, 12), bool))
    dyn = {"routes": [[(1, 11), (1, 0)]], "kinds": ["person"], "speed": (0.8, 0.8), "yield_to_agv": True}
    env = AGVGridEnv(map=g, start=(1, 0), goal=(1, 11), waypoints=[(1, c) for c in range(12)], planner=None,
                     dynamic_obstacles=dyn)
    env.reset(seed=0)
    for _ in range(150):
        *_, info = env.step(np.array([0.0, 0.0], np.float32))  # the AGV stands in its way
    assert info["dynamic_collisions"] == 0


def test_bad_dynamic_arguments_are_refused() -> None:
    rule = DynamicObstaclesRule()
    assert rule.parse("x", "6") == DynamicSpec(count=6)
    spec = rule.parse("x", "count:4,kinds:person,speed:0.2..0.5,behaviour:crossing,yield_to_agv:true")
    assert spec == DynamicSpec(count=4, kinds=("person",), speed=(0.2, 0.5), behaviour="crossing", yield_to_agv=True)
    for bad in ({"count": -1}, {"kinds": ["robot"]}, {"behaviour": "dance"}, {"speed": (1.0, 0.5)}, {"colour": 1}, "6"):
        with pytest.raises(ValueError, match="dynamic_obstacles"):
            AGVGridEnv(dynamic_obstacles=bad)
    with pytest.raises(ValueError, match="cells larger"):
        AGVGridEnv(map={"size": 10, "cell_size": 0.5}, dynamic_obstacles=2)
